#!/usr/bin/env node
// Checks recorded server traffic against the wire format in proto/.
//
// Usage: node validate_responses.mjs DUMP_DIR [--openapi path/to/openapi.json]
//
// Every DUMP_DIR/*.json file is one recorded message:
//   {"schema": "<name>", "kind": "request" | "response", "status": <int>,
//    "method": "POST", "path": "/v1/shapes/<id>/deform", "body": <json>}
// ("status" only for responses). Each body must validate against
// proto/schemas/<name>.json, and the message must be one that proto/openapi.json
// declares: a response's status must be listed for its method and path (a path
// the document does not list must be a 404, an unlisted method on a listed path
// a 405, both with the error schema), and where the document names a JSON
// schema for that request body or status it must be <name>.
//
// Prints one line per failing file and then "N passed, M failed"; exits 1 on any
// failure, and also when DUMP_DIR holds no dump at all (nothing checked is a failure).

import fs from "node:fs";
import path from "node:path";
import {
  DEFAULT_OPENAPI,
  LoadError,
  declaredResponse,
  formatAjvErrors,
  loadJson,
  loadSchemas,
  matchPath,
  schemaRefName,
} from "./common.mjs";

function usage(msg) {
  console.error(`error: ${msg}`);
  console.error("usage: node validate_responses.mjs DUMP_DIR [--openapi path/to/openapi.json]");
  console.log("0 passed, 0 failed");
  process.exit(2);
}

const args = process.argv.slice(2);
let dumpDir = null;
let openapiFile = DEFAULT_OPENAPI;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--openapi") {
    if (i + 1 >= args.length) usage("--openapi needs a file");
    openapiFile = args[++i];
  } else if (dumpDir === null) {
    dumpDir = args[i];
  } else {
    usage(`unexpected argument ${args[i]}`);
  }
}
if (dumpDir === null) usage("no dump directory given");
openapiFile = path.resolve(openapiFile);
const schemaDir = path.join(path.dirname(openapiFile), "schemas");

let doc, ajv, schemas;
try {
  doc = loadJson(openapiFile);
  ({ ajv, schemas } = loadSchemas(schemaDir));
} catch (e) {
  console.error(`error: ${e instanceof LoadError ? e.message : e.stack}`);
  console.log("0 passed, 0 failed");
  process.exit(2);
}

let files;
try {
  files = fs
    .readdirSync(dumpDir, { withFileTypes: true })
    .filter((d) => d.isFile() && d.name.endsWith(".json"))
    .map((d) => d.name)
    .sort();
} catch (e) {
  console.error(`error: cannot read dump directory ${dumpDir} (${e.code ?? e.message}): did the tests that record responses run?`);
  console.log("0 passed, 0 failed");
  process.exit(1);
}
if (files.length === 0) {
  console.error(`error: no *.json dump in ${dumpDir}: nothing was checked, which counts as a failure`);
  console.log("0 passed, 0 failed");
  process.exit(1);
}

// @return list of problems of one dump (empty when it passes)
function checkDump(dump) {
  const problems = [];
  if (!dump || typeof dump !== "object" || Array.isArray(dump)) return ["not a JSON object"];
  const { kind, method, status } = dump;
  const reqPath = dump.path;
  if (typeof dump.schema !== "string" || dump.schema === "") problems.push('"schema" must be a schema name');
  if (kind !== "request" && kind !== "response") problems.push('"kind" must be "request" or "response"');
  if (typeof method !== "string" || !/^[A-Za-z]+$/.test(method)) problems.push('"method" must be an HTTP method');
  if (typeof reqPath !== "string" || !reqPath.startsWith("/")) problems.push('"path" must be a path starting with "/"');
  if (kind === "response" && !(Number.isInteger(status) && status >= 100 && status <= 599)) {
    problems.push('"status" must be an HTTP status code');
  }
  if (!("body" in dump)) problems.push('"body" is missing');
  if (problems.length) return problems;

  const name = dump.schema.replace(/\.json$/, "");
  if (!schemas.has(name)) return [`no schema ${name}.json in ${schemaDir}`];

  // The body against its schema.
  const validate = ajv.getSchema(`${name}.json`);
  if (!validate(dump.body)) problems.push(`body: ${formatAjvErrors(validate.errors)}`);

  // The message against the document.
  const m = method.toLowerCase();
  const match = matchPath(doc, reqPath);
  const declaredAs = (schema) => schemaRefName(schema);
  if (kind === "response") {
    if (!match) {
      if (status !== 404 || name !== "error") {
        problems.push(`${reqPath} is not a path of the document, so only 404 with the error schema can answer it`);
      }
    } else if (!match.item[m]) {
      if (status !== 405 || name !== "error") {
        problems.push(`${match.template} has no ${method.toUpperCase()} operation, so only 405 with the error schema can answer it`);
      }
    } else {
      const op = match.item[m];
      const declared = declaredResponse(doc, op, status);
      if (!declared) {
        problems.push(
          `status ${status} is not declared for ${method.toUpperCase()} ${match.template} ` +
            `(declared: ${Object.keys(op.responses ?? {}).join(", ")})`,
        );
      } else {
        const json = declared.response.content?.["application/json"];
        if (!json) {
          problems.push(`the document declares no JSON body for ${method.toUpperCase()} ${match.template} ${declared.key}`);
        } else {
          const expected = declaredAs(json.schema);
          if (expected && expected !== name) {
            problems.push(`the document declares ${expected}.json for ${method.toUpperCase()} ${match.template} ${declared.key}, not ${name}.json`);
          }
        }
      }
    }
  } else {
    const op = match?.item[m];
    if (!op) {
      problems.push(`${method.toUpperCase()} ${reqPath} is not an operation of the document`);
    } else {
      const json = op.requestBody?.content?.["application/json"];
      if (!json) {
        problems.push(`${method.toUpperCase()} ${match.template} declares no JSON request body`);
      } else {
        const expected = declaredAs(json.schema);
        if (expected && expected !== name) {
          problems.push(`the document declares ${expected}.json as the body of ${method.toUpperCase()} ${match.template}, not ${name}.json`);
        }
      }
    }
  }
  return problems;
}

let passed = 0;
let failed = 0;
for (const f of files) {
  const file = path.join(dumpDir, f);
  let dump;
  let problems;
  try {
    dump = loadJson(file);
    problems = checkDump(dump);
  } catch (e) {
    problems = [e instanceof LoadError ? e.message : String(e.stack ?? e)];
  }
  if (problems.length === 0) {
    passed++;
    continue;
  }
  failed++;
  const what =
    dump && typeof dump === "object"
      ? `${dump.schema ?? "?"} (${dump.kind ?? "?"} ${dump.method ?? "?"} ${dump.path ?? "?"}` +
        `${dump.kind === "response" ? ` ${dump.status ?? "?"}` : ""})`
      : "?";
  console.log(`FAIL ${file}: ${what}: ${problems.join(" | ").replace(/\s*\n\s*/g, " ")}`);
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed === 0 ? 0 : 1);
