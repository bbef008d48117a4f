// Validate GLB files with the Khronos glTF validator; prints one JSON summary per file.
// Usage: node tools/validate_gltf.mjs FILE.glb [...]; exits 1 if any file has errors.
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

let failed = false;
for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(await readFile(path)), {
    maxIssues: 50,
  });
  const { numErrors, numWarnings } = report.issues;
  const errors = report.issues.messages.filter((m) => m.severity === 0);
  console.log(JSON.stringify({ path, numErrors, numWarnings, errors }));
  failed ||= numErrors > 0;
}
process.exit(failed ? 1 : 0);
