// Test harness only: Khronos' glTF-Validator on each file given; prints one JSON report summary per file.
//   node harness/validate.mjs FILE.glb ...
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const out = [];
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(await readFile(path)), { maxIssues: 100 });
  const issues = report.issues;
  out.push({ path, errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos,
             messages: issues.messages.filter((m) => m.severity <= 1).map((m) => `${m.code} ${m.pointer || ""}: ${m.message}`) });
}
process.stdout.write(JSON.stringify(out) + "\n");
