// Validate glTF/GLB files with the Khronos glTF-Validator; print {file: [{code, severity, pointer}]} as JSON.
// Usage: node tests/gltf_validate.mjs FILE...   (severity 0 is an error)
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const out = {};
for (const file of process.argv.slice(2)) {
  const data = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      readFile(path.join(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  out[file] = report.issues.messages.map((m) => ({ code: m.code, severity: m.severity, pointer: m.pointer || "" }));
}
console.log(JSON.stringify(out));
