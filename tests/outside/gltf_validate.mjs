// Runs the Khronos glTF-Validator (npm gltf-validator) on files envmotion wrote; fails on any error
// or warning and prints every message it reports.
// usage: node gltf_validate.mjs FILE.gltf|FILE.glb...
import { readFileSync } from 'node:fs';
import validator from 'gltf-validator';

let bad = 0;
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), { maxIssues: 100 });
  const i = report.issues;
  console.log(`glTF-Validator ${report.validatorVersion} on ${file.split('/').pop()}: ${i.numErrors} errors, ` +
              `${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
  for (const m of i.messages) console.log(`  [${['error', 'warning', 'info', 'hint'][m.severity]}] ${m.code} ${m.pointer ?? ''}: ${m.message}`);
  if (i.numErrors > 0 || i.numWarnings > 0) ++bad;
}
process.exit(bad === 0 ? 0 : 1);
