// The viewer page's script: loads the .glb with three.js' GLTFLoader, places it with mm-render's camera
// model (runtime/render/rasterizer.h: camera at the origin looking down -z, pixel centres at integers, the
// image centre at ((width - 1) / 2, (height - 1) / 2) plus the principal point offset; the model rotated by
// R = Rz(roll) Ry(yaw) Rx(pitch), then translated), and adds one slider per morph target.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const params = new URLSearchParams(location.search);
const numbers = (name, fallback) => (params.get(name) ?? fallback).split(',').map(Number);
const [width] = numbers('width', '640');
const [height] = numbers('height', '480');
const [focal] = numbers('focal', '1000');
const [ppx, ppy] = numbers('principal', '0,0');
const translationMm = numbers('translation', '0,0,-1000');
const rotationDeg = numbers('rotation', '0,0,0');
const status = document.getElementById('status');

const canvas = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, alpha: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(width, height, true);
renderer.setClearColor(0x000000, 0);  // transparent: the screenshot's alpha is the face mask

// The pinhole camera of mm-render as an OpenGL projection (rows: x, y, depth, w = -z).
const near = 0.01, far = 100;  // metres
const camera = new THREE.PerspectiveCamera();
camera.projectionMatrix.set(
  2 * focal / width, 0, -2 * ppx / width, 0,
  0, 2 * focal / height, 2 * ppy / height, 0,
  0, 0, -(far + near) / (far - near), -2 * far * near / (far - near),
  0, 0, -1, 0);
camera.projectionMatrixInverse.copy(camera.projectionMatrix).invert();

// mm-render's light: ambient 0.6 and a parallel light 0.4 from the camera (three.js' Lambert term is
// albedo / pi times irradiance, hence the factor pi).
const scene = new THREE.Scene();
scene.add(new THREE.AmbientLight(0xffffff, 0.6 * Math.PI));
const sun = new THREE.DirectionalLight(0xffffff, 0.4 * Math.PI);
sun.position.set(0, 0, 1);
scene.add(sun);

const pose = new THREE.Group();
const deg = Math.PI / 180;
pose.rotation.set(rotationDeg[0] * deg, rotationDeg[1] * deg, rotationDeg[2] * deg, 'ZYX');  // Rz Ry Rx
pose.position.set(translationMm[0] / 1000, translationMm[1] / 1000, translationMm[2] / 1000);
scene.add(pose);

const render = () => renderer.render(scene, camera);

function addSliders(meshes) {
  const names = Object.keys(meshes[0].morphTargetDictionary ?? {});
  const box = document.getElementById('sliders');
  for (const name of names) {
    const label = document.createElement('label');
    label.innerHTML = '<span></span><input type="range" min="-1" max="2" step="0.05" value="0"><output>0</output>';
    label.querySelector('span').textContent = name;
    label.querySelector('span').title = name;
    const input = label.querySelector('input');
    input.dataset.target = name;
    input.addEventListener('input', () => {
      const w = Number(input.value);
      for (const m of meshes) m.morphTargetInfluences[m.morphTargetDictionary[name]] = w;
      label.querySelector('output').textContent = w.toFixed(2);
      render();
    });
    box.appendChild(label);
  }
  return names;
}

window.viewer = new Promise((resolve, reject) => {
  new GLTFLoader().load(params.get('model') ?? '/model.glb', (gltf) => {
    pose.add(gltf.scene);
    const meshes = [];
    gltf.scene.traverse((o) => { if (o.isMesh && o.morphTargetDictionary) meshes.push(o); });
    let vertices = 0;
    gltf.scene.traverse((o) => { if (o.isMesh) vertices += o.geometry.attributes.position.count; });
    const names = meshes.length ? addSliders(meshes) : [];
    status.textContent = `${vertices} vertices, ${names.length} morph targets`;
    render();
    resolve({ vertices, targetNames: names, webgl: renderer.getContext().getParameter(renderer.getContext().VERSION) });
  }, undefined, (error) => {
    status.textContent = `failed: ${error.message ?? error}`;
    reject(new Error(String(error.message ?? error)));
  });
});
