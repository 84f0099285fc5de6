// Runs the Khronos glTF validator (npm gltf-validator) on glTF files and prints one summary line per file:
//   node tools/clients/validate.mjs FILE.glb... [--json REPORT.json]
// Exit status 0 when no file has an error, 1 when one has (its errors are listed), 2 on bad usage.
import { readFile, writeFile } from 'node:fs/promises';
import { basename } from 'node:path';
import validator from 'gltf-validator';

const args = process.argv.slice(2);
let reportPath = '';
const files = [];
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--json') reportPath = args[++i] ?? '';
  else files.push(args[i]);
}
if (files.length === 0 || (args.includes('--json') && !reportPath)) {
  console.error('validate: usage: node validate.mjs FILE.glb... [--json REPORT.json]');
  process.exit(2);
}

let failed = false;
const reports = [];
for (const file of files) {
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (e) {
    console.error(`validate: ${file}: ${e.message}`);
    process.exit(1);
  }
  const report = await validator.validateBytes(bytes, { uri: basename(file), maxIssues: 1000 });
  const issues = report.issues;
  const info = report.info ?? {};
  console.log(`validate: ${file}: ${issues.numErrors} errors, ${issues.numWarnings} warnings, ` +
              `${issues.numInfos} infos, ${issues.numHints} hints; ${info.totalVertexCount ?? '?'} vertices, ` +
              `${info.totalTriangleCount ?? '?'} triangles, max ${info.maxAttributes ?? '?'} attributes ` +
              `(validator ${report.validatorVersion})`);
  for (const m of issues.messages) {
    if (m.severity <= 1) console.log(`  ${m.severity === 0 ? 'error' : 'warning'} ${m.code}: ${m.message} ${m.pointer ?? ''}`);
  }
  if (issues.numErrors > 0) failed = true;
  reports.push(report);
}
if (reportPath) await writeFile(reportPath, JSON.stringify(reports.length === 1 ? reports[0] : reports, null, 1));
process.exit(failed ? 1 : 0);
