// Opens the viewer page (viewer/) in Debian's headless chromium through playwright-core, sets one morph
// target's slider, takes a screenshot of the canvas, and compares its face mask (the alpha of the transparent
// background) with reference renders (mm-render's PNG on a black background, or Blender's RGBA render): the
// intersection over union of the masks, which must reach --min-iou.
//   node browser-check.mjs --model F.glb --screenshot OUT.png --width W --height H --focal F
//        --translation X,Y,Z --rotation P,Y,R [--principal X,Y] [--target NAME --weight W]
//        [--reference REF.png]... [--min-iou 0.9] [--base BASE.png --min-change-iou 0.8] [--page PAGE.png]
// --page: also a screenshot of the whole page (the canvas and the sliders).
// With --base (our render of the instance without the target), also the IoU of what the target changes: the
// pixels where the screenshot's mask differs from the base's against those where the first reference's does
// (near 0 when the slider did nothing, however close the whole masks are).
// The page is served on 127.0.0.1 (a port the system picks) from this folder; /model.glb is the model.
import { createServer } from 'node:http';
import { mkdtemp, readFile, rm } from 'node:fs/promises';
import { tmpdir } from 'node:os';
import { dirname, extname, join, normalize, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const fail = (message, code = 1) => { console.error(`browser-check: ${message}`); process.exit(code); };

function parseArgs(argv) {
  const o = { references: [], weight: '1', principal: '0,0', minIou: 0.9, target: '', base: '', minChangeIou: 0.8 };
  const keys = { '--model': 'model', '--screenshot': 'screenshot', '--width': 'width', '--height': 'height',
                 '--focal': 'focal', '--translation': 'translation', '--rotation': 'rotation',
                 '--principal': 'principal', '--target': 'target', '--weight': 'weight', '--min-iou': 'minIou',
                 '--base': 'base', '--min-change-iou': 'minChangeIou', '--page': 'page' };
  for (let i = 0; i < argv.length; i += 2) {
    if (argv[i + 1] === undefined) fail(`${argv[i]}: missing value`, 2);
    if (argv[i] === '--reference') o.references.push(argv[i + 1]);
    else if (keys[argv[i]]) o[keys[argv[i]]] = argv[i + 1];
    else fail(`unknown option ${argv[i]}`, 2);
  }
  for (const k of ['model', 'screenshot', 'width', 'height', 'focal', 'translation', 'rotation']) {
    if (!o[k]) fail(`--${k} is required`, 2);
  }
  o.minIou = Number(o.minIou);
  o.minChangeIou = Number(o.minChangeIou);
  if (o.base && !o.references.length) fail('--base needs a --reference', 2);
  return o;
}

const types = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.json': 'application/json',
                '.glb': 'model/gltf-binary', '.png': 'image/png' };

// Files of this folder only (the viewer and node_modules/three), and the model under /model.glb.
function serve(modelPath) {
  const server = createServer(async (req, res) => {
    const path = decodeURIComponent(new URL(req.url, 'http://localhost').pathname);
    const file = path === '/model.glb' ? modelPath : normalize(join(here, path.endsWith('/') ? path + 'index.html' : path));
    if (file !== modelPath && !file.startsWith(here + '/')) { res.writeHead(403).end(); return; }
    try {
      const body = await readFile(file);
      res.writeHead(200, { 'Content-Type': types[extname(file)] ?? 'application/octet-stream' }).end(body);
    } catch {
      res.writeHead(404).end();
    }
  });
  return new Promise((ok) => server.listen(0, '127.0.0.1', () => ok(server)));
}

// In the page (it decodes PNGs): the mask of each image, alpha > 127 where the image has transparency,
// else a pixel brighter than the black background; IoU of the first against each of the others.
async function maskIou({ images, withBase }) {
  const masks = [];
  for (const url of images) {
    const bitmap = await createImageBitmap(await (await fetch(url)).blob());
    const c = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = c.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const d = g.getImageData(0, 0, bitmap.width, bitmap.height).data;
    let transparent = false;
    for (let i = 3; i < d.length; i += 4) if (d[i] < 255) { transparent = true; break; }
    const m = new Uint8Array(bitmap.width * bitmap.height);
    for (let p = 0; p < m.length; ++p) {
      m[p] = transparent ? d[4 * p + 3] > 127 : Math.max(d[4 * p], d[4 * p + 1], d[4 * p + 2]) > 4;
    }
    masks.push({ m, width: bitmap.width, height: bitmap.height });
  }
  const iou = (a, b) => {
    if (a.width !== b.width || a.height !== b.height) return { error: `${b.width} x ${b.height}, not ${a.width} x ${a.height}` };
    let both = 0, either = 0, areaA = 0, areaB = 0;
    for (let p = 0; p < a.m.length; ++p) {
      both += a.m[p] & b.m[p];
      either += a.m[p] | b.m[p];
      areaA += a.m[p];
      areaB += b.m[p];
    }
    return { iou: either ? both / either : 0, areaA, areaB };
  };
  const base = withBase ? masks.pop() : null;
  const results = masks.slice(1).map((b) => iou(masks[0], b));
  if (base && !results[0].error && !iou(masks[0], base).error) {
    const change = (m) => ({ ...m, m: m.m.map((v, p) => v ^ base.m[p]) });
    results.push(iou(change(masks[0]), change(masks[1])));
  }
  return results;
}

// The morph target names the file itself lists (mesh.extras.targetNames of its JSON chunk).
async function fileTargetNames(path) {
  const b = await readFile(path);
  if (b.length < 20 || b.readUInt32LE(0) !== 0x46546c67) fail(`${path}: not a GLB file`);
  const doc = JSON.parse(b.subarray(20, 20 + b.readUInt32LE(12)).toString('utf8'));
  return doc.meshes.flatMap((m) => m.extras?.targetNames ?? []);
}

const o = parseArgs(process.argv.slice(2));
const expectedNames = await fileTargetNames(o.model);
const started = Date.now();
const server = await serve(resolve(o.model));
const port = server.address().port;
const profile = await mkdtemp(join(tmpdir(), 'mm-chromium-'));
let context;
let exitCode = 0;
try {
  context = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium',
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync',
           '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
    viewport: { width: Number(o.width) + 320, height: Math.max(Number(o.height), 400) },
  });
  const page = context.pages()[0] ?? await context.newPage();
  page.on('pageerror', (e) => console.error(`browser-check: page error: ${e.message}`));
  const query = new URLSearchParams({ model: '/model.glb', width: o.width, height: o.height, focal: o.focal,
                                      principal: o.principal, translation: o.translation, rotation: o.rotation });
  await page.goto(`http://127.0.0.1:${port}/viewer/index.html?${query}`);
  const info = await page.evaluate(() => window.viewer);
  console.log(`browser-check: ${await context.browser()?.version?.() ?? 'chromium'}; ${info.webgl}; ` +
              `${info.vertices} vertices, ${info.targetNames.length} morph targets: ${info.targetNames.join(', ')}`);
  if (info.targetNames.join('\n') !== expectedNames.join('\n')) {
    throw new Error(`the page's morph targets are not the file's ${expectedNames.length} targetNames`);
  }
  console.log(`browser-check: the sliders are the file's targetNames`);
  if (o.target) {
    if (!info.targetNames.includes(o.target)) throw new Error(`no morph target "${o.target}" in ${o.model}`);
    await page.locator(`input[data-target="${o.target}"]`).fill(o.weight);
    console.log(`browser-check: slider "${o.target}" set to ${o.weight}`);
  }
  const shot = await page.locator('#view').screenshot({ path: o.screenshot, omitBackground: true });
  console.log(`browser-check: wrote ${o.screenshot}`);
  if (o.page) {
    await page.screenshot({ path: o.page });
    console.log(`browser-check: wrote ${o.page}`);
  }
  if (o.references.length) {
    const urls = [`data:image/png;base64,${shot.toString('base64')}`];
    for (const r of [...o.references, ...(o.base ? [o.base] : [])]) {
      urls.push(`data:image/png;base64,${(await readFile(r)).toString('base64')}`);
    }
    const results = await page.evaluate(maskIou, { images: urls, withBase: Boolean(o.base) });
    const change = o.base ? results.pop() : null;
    results.forEach((r, i) => {
      if (r.error) { console.log(`browser-check: ${o.references[i]}: ${r.error}`); exitCode = 1; return; }
      const ok = r.iou >= o.minIou;
      console.log(`browser-check: mask IoU with ${o.references[i]}: ${r.iou.toFixed(4)} (screenshot ${r.areaA} px, ` +
                  `reference ${r.areaB} px; bound ${o.minIou}) ${ok ? 'ok' : 'BELOW THE BOUND'}`);
      if (!ok) exitCode = 1;
    });
    if (o.base) {
      if (!change || change.error) { console.log('browser-check: --base: sizes differ'); exitCode = 1; }
      else {
        const ok = change.iou >= o.minChangeIou;
        console.log(`browser-check: IoU of the change from ${o.base}: ${change.iou.toFixed(4)} (screenshot ` +
                    `${change.areaA} px changed, ${o.references[0]} ${change.areaB} px; bound ${o.minChangeIou}) ` +
                    `${ok ? 'ok' : 'BELOW THE BOUND'}`);
        if (!ok) exitCode = 1;
      }
    }
  }
} catch (e) {
  console.error(`browser-check: ${e.message.split('\n')[0]}`);
  exitCode = 1;
} finally {
  await context?.close();
  server.close();
  await rm(profile, { recursive: true, force: true });
}
console.log(`browser-check: ${((Date.now() - started) / 1000).toFixed(1)} s`);
process.exit(exitCode);
