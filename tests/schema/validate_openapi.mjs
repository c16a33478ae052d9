#!/usr/bin/env node
// Validates the wire-format documents:
//   1. proto/openapi.json with @apidevtools/swagger-parser (OpenAPI 3.1 meta-schema,
//      resolving the relative schema $refs from disk);
//   2. the rules of the OpenAPI specification that its meta-schema cannot express
//      (unique operationIds, path parameters declared, ...) and this project's
//      conventions (one error schema, a 500 on every operation, ...);
//   3. every proto/schemas/*.json compiles under Ajv's draft 2020-12 in strict mode,
//      is one of the fixed message names, and its examples validate; response
//      objects are open and request objects closed;
//   4. every $ref of the document and of the schemas resolves, and every message
//      schema is used by some operation.
//
// Usage: node validate_openapi.mjs [path/to/openapi.json]   (schemas are read from
// the "schemas" folder beside it). Exits 1 listing every problem found.

import path from "node:path";
import SwaggerParser from "@apidevtools/swagger-parser";
import {
  DEFAULT_OPENAPI,
  HTTP_METHODS,
  LoadError,
  RESPONSE_SCHEMAS,
  SCHEMA_NAMES,
  SHARED_SCHEMAS,
  derefLocal,
  formatAjvErrors,
  getPointer,
  loadJson,
  loadSchemas,
  schemaRefName,
} from "./common.mjs";

const DRAFT_2020_12 = "https://json-schema.org/draft/2020-12/schema";
// Keys whose values are data, not schema or document structure: a "$ref" inside is not a reference.
const DATA_KEYS = new Set(["examples", "example", "const", "enum", "default"]);

const openapiFile = path.resolve(process.argv[2] ?? DEFAULT_OPENAPI);
const schemaDir = path.join(path.dirname(openapiFile), "schemas");
const problems = [];
const problem = (where, msg) => problems.push(`${where}: ${msg}`);
const rel = (f) => {
  const r = path.relative(process.cwd(), f);
  return r === "" || r.startsWith("..") ? f : r;
};

function finish(summary) {
  if (problems.length) {
    for (const p of problems) console.error(`error: ${p}`);
    console.error(`FAILED: ${problems.length} problem(s) in ${rel(openapiFile)} and ${rel(schemaDir)}`);
    process.exit(1);
  }
  console.log(summary);
}

// Calls visit(ref, jsonPointerOfTheRefObject) for every "$ref" string under node.
function walkRefs(node, pointer, visit) {
  if (Array.isArray(node)) {
    node.forEach((v, i) => walkRefs(v, `${pointer}/${i}`, visit));
  } else if (node && typeof node === "object") {
    if (typeof node.$ref === "string") visit(node.$ref, pointer);
    for (const [k, v] of Object.entries(node)) {
      if (DATA_KEYS.has(k)) continue;
      walkRefs(v, `${pointer}/${k.replace(/~/g, "~0").replace(/\//g, "~1")}`, visit);
    }
  }
}

function findAnchor(node, anchor) {
  if (!node || typeof node !== "object") return undefined;
  if (!Array.isArray(node) && node.$anchor === anchor) return node;
  for (const [k, v] of Object.entries(node)) {
    if (DATA_KEYS.has(k)) continue;
    const hit = findAnchor(v, anchor);
    if (hit !== undefined) return hit;
  }
  return undefined;
}

const fileCache = new Map();
function loadCached(file) {
  if (!fileCache.has(file)) {
    try {
      fileCache.set(file, { value: loadJson(file) });
    } catch (e) {
      fileCache.set(file, { error: e.message });
    }
  }
  return fileCache.get(file);
}

// Resolves a $ref written in fromFile. @return {file, node} or {error}
function resolveRef(ref, fromFile) {
  const hash = ref.indexOf("#");
  const filePart = hash < 0 ? ref : ref.slice(0, hash);
  const fragment = hash < 0 ? "" : ref.slice(hash + 1);
  if (/^[a-z][a-z0-9+.-]*:/i.test(filePart)) {
    return { error: "absolute URI; references must be relative so that they resolve both on disk and over HTTP" };
  }
  const file = filePart ? path.resolve(path.dirname(fromFile), filePart) : fromFile;
  if (path.dirname(file) !== schemaDir && file !== openapiFile) {
    return { error: `points outside ${rel(schemaDir)}` };
  }
  const loaded = loadCached(file);
  if (loaded.error) return { error: loaded.error };
  let node;
  if (fragment === "") node = loaded.value;
  else if (fragment.startsWith("/")) node = getPointer(loaded.value, fragment);
  else node = findAnchor(loaded.value, fragment);
  if (node === undefined) return { error: `fragment #${fragment} not found in ${rel(file)}` };
  return { file, node };
}

// ---------------------------------------------------------------- load
let doc;
try {
  doc = loadJson(openapiFile);
} catch (e) {
  problem(rel(openapiFile), e.message);
  finish();
}
if (typeof doc.openapi !== "string" || !doc.openapi.startsWith("3.1.")) {
  problem(rel(openapiFile), `"openapi" is ${JSON.stringify(doc.openapi)}; this project's document is OpenAPI 3.1.x`);
}

// ---------------------------------------------------------------- 1. real validator
try {
  await SwaggerParser.validate(openapiFile);
} catch (e) {
  problem(`swagger-parser ${rel(openapiFile)}`, e.message.trim().replace(/\n+/g, "\n    "));
}

// ---------------------------------------------------------------- 3. schema files
let ajv = null;
let schemas = new Map();
try {
  ({ ajv, schemas } = loadSchemas(schemaDir));
} catch (e) {
  problem(rel(schemaDir), e.message);
}
for (const name of SCHEMA_NAMES) {
  if (!schemas.has(name)) problem(rel(schemaDir), `missing schema file ${name}.json`);
}
for (const [name, schema] of schemas) {
  const where = rel(path.join(schemaDir, `${name}.json`));
  if (!SCHEMA_NAMES.includes(name)) problem(where, `unexpected schema file; the message schemas are: ${SCHEMA_NAMES.join(", ")}`);
  if (schema.$schema !== DRAFT_2020_12) problem(where, `"$schema" must be "${DRAFT_2020_12}"`);
  if (schema.$id !== `${name}.json`) problem(where, `"$id" must be the file name "${name}.json", not ${JSON.stringify(schema.$id)}`);
  if (RESPONSE_SCHEMAS.includes(name)) {
    if (!Array.isArray(schema.required) || schema.required.length === 0) {
      problem(where, "a response schema must list its required members");
    }
    (function noClosedObjects(node, ptr) {
      if (!node || typeof node !== "object") return;
      for (const key of ["additionalProperties", "unevaluatedProperties"]) {
        if (node[key] === false) problem(where, `${ptr || "/"}: ${key}: false in a response schema (clients must tolerate extensions)`);
      }
      for (const [k, v] of Object.entries(node)) if (!DATA_KEYS.has(k)) noClosedObjects(v, `${ptr}/${k}`);
    })(schema, "");
  } else if (!SHARED_SCHEMAS.includes(name)) {
    // The server answers a member a request schema does not list with a 400,
    // so every object it describes is closed. The properties of an if, then
    // or else only add conditions to the object around them.
    (function closedObjects(node, ptr) {
      if (!node || typeof node !== "object") return;
      if (!Array.isArray(node) && node.properties && typeof node.properties === "object" &&
          node.additionalProperties !== false && node.unevaluatedProperties !== false) {
        problem(where, `${ptr || "/"}: an object of a request schema must say additionalProperties: false (the server rejects unknown members)`);
      }
      for (const [k, v] of Object.entries(node)) {
        if (DATA_KEYS.has(k)) continue;
        if (["if", "then", "else"].includes(k)) {
          for (const [ck, cv] of Object.entries(v ?? {})) if (ck !== "properties") closedObjects(cv, `${ptr}/${k}/${ck}`);
        } else {
          closedObjects(v, `${ptr}/${k}`);
        }
      }
    })(schema, "");
  }
}
// Each name in a "required" must be a declared property of that schema or, for the
// branches of oneOf/anyOf/allOf and the then/else of an if, of the schemas holding
// them (catches misspellings).
for (const [name, schema] of schemas) {
  const where = rel(path.join(schemaDir, `${name}.json`));
  (function checkRequired(node, ptr, parentProps) {
    if (!node || typeof node !== "object" || Array.isArray(node)) return;
    const own = node.properties && typeof node.properties === "object" ? Object.keys(node.properties) : [];
    if (Array.isArray(node.required)) {
      for (const r of node.required) {
        if (!own.includes(r) && !parentProps.includes(r)) problem(where, `${ptr || "/"}: required "${r}" is not a declared property`);
      }
    }
    for (const [k, v] of Object.entries(node)) {
      if (DATA_KEYS.has(k)) continue;
      if (["oneOf", "anyOf", "allOf"].includes(k) && Array.isArray(v)) {
        v.forEach((branch, i) => checkRequired(branch, `${ptr}/${k}/${i}`, [...own, ...parentProps]));
      } else if (["then", "else"].includes(k)) {
        checkRequired(v, `${ptr}/${k}`, [...own, ...parentProps]);
      } else if (Array.isArray(v)) {
        v.forEach((x, i) => checkRequired(x, `${ptr}/${k}/${i}`, []));
      } else if (k === "properties" || k === "$defs" || k === "patternProperties") {
        for (const [pk, pv] of Object.entries(v ?? {})) checkRequired(pv, `${ptr}/${k}/${pk}`, []);
      } else {
        checkRequired(v, `${ptr}/${k}`, []);
      }
    }
  })(schema, "", []);
}
if (ajv) {
  for (const name of schemas.keys()) {
    const where = rel(path.join(schemaDir, `${name}.json`));
    let validate;
    try {
      validate = ajv.getSchema(`${name}.json`);
      if (!validate) throw new Error("not registered");
    } catch (e) {
      problem(where, `does not compile under Ajv draft 2020-12 (strict): ${e.message}`);
      continue;
    }
    // Examples are documentation that must not lie: each one validates.
    const schema = schemas.get(name);
    const targets = [["", schema]];
    for (const [def, sub] of Object.entries(schema.$defs ?? {})) targets.push([`#/$defs/${def}`, sub]);
    for (const [frag, sub] of targets) {
      if (!Array.isArray(sub.examples)) continue;
      let v;
      try {
        v = frag ? ajv.getSchema(`${name}.json${frag}`) : validate;
      } catch (e) {
        problem(where, `${frag}: does not compile: ${e.message}`);
        continue;
      }
      sub.examples.forEach((ex, i) => {
        if (!v(ex)) problem(where, `${frag || "#"}/examples/${i} does not validate: ${formatAjvErrors(v.errors)}`);
      });
    }
  }
}

// ---------------------------------------------------------------- 4. references
const checkRefsOf = (file, value) =>
  walkRefs(value, "", (ref, ptr) => {
    const r = resolveRef(ref, file);
    if (r.error) problem(`${rel(file)}#${ptr}`, `$ref "${ref}": ${r.error}`);
  });
checkRefsOf(openapiFile, doc);
for (const name of schemas.keys()) checkRefsOf(path.join(schemaDir, `${name}.json`), schemas.get(name));

walkRefs(doc, "", (ref, ptr) => {
  if (ref.startsWith("#")) return;
  const file = ref.split("#")[0];
  const m = /^(?:\.\/)?schemas\/([A-Za-z0-9_]+)\.json$/.exec(file);
  if (!m || !SCHEMA_NAMES.includes(m[1])) {
    problem(`${rel(openapiFile)}#${ptr}`, `$ref "${ref}" is not one of the message schemas schemas/<name>.json`);
  }
});

const referencedByDoc = new Set();
walkRefs(doc, "", (ref) => {
  const m = /^(?:\.\/)?schemas\/([A-Za-z0-9_]+)\.json/.exec(ref);
  if (m) referencedByDoc.add(m[1]);
});
// Schemas that the operations actually use, following refs through components and schema files.
const usedByOperations = new Set();
{
  const seen = new Set();
  const queue = [];
  walkRefs(doc.paths ?? {}, "", (ref) => queue.push([ref, openapiFile]));
  while (queue.length) {
    const [ref, from] = queue.pop();
    const r = resolveRef(ref, from);
    if (r.error) continue; // reported above
    const key = `${r.file}|${ref.includes("#") ? ref.slice(ref.indexOf("#")) : ""}`;
    if (seen.has(key)) continue;
    seen.add(key);
    if (r.file !== openapiFile) usedByOperations.add(path.basename(r.file, ".json"));
    walkRefs(r.node, "", (next) => queue.push([next, r.file]));
  }
}
for (const name of SCHEMA_NAMES) {
  if (!referencedByDoc.has(name)) problem(rel(openapiFile), `schema ${name}.json is not referenced by the document`);
  else if (!usedByOperations.has(name)) problem(rel(openapiFile), `schema ${name}.json is not used by any operation`);
}

// ---------------------------------------------------------------- 2. specification rules and conventions
const safeDeref = (obj, where) => {
  try {
    return derefLocal(doc, obj);
  } catch (e) {
    problem(where, e.message);
    return null;
  }
};
const operationIds = new Map();
let operationCount = 0;
for (const [template, item] of Object.entries(doc.paths ?? {})) {
  const templateParams = [...template.matchAll(/\{([^}]+)\}/g)].map((m) => m[1]);
  const pathLevel = (item.parameters ?? []).map((p, i) => safeDeref(p, `paths${template}/parameters/${i}`)).filter(Boolean);
  for (const method of HTTP_METHODS) {
    const op = item[method];
    if (!op) continue;
    operationCount++;
    const where = `${method.toUpperCase()} ${template}`;
    if (!op.operationId) problem(where, "has no operationId");
    else if (operationIds.has(op.operationId)) problem(where, `operationId "${op.operationId}" also used by ${operationIds.get(op.operationId)}`);
    else operationIds.set(op.operationId, where);

    // Parameters: operation-level ones override path-level ones with the same name and location.
    const opLevel = (op.parameters ?? []).map((p, i) => safeDeref(p, `${where} parameters/${i}`)).filter(Boolean);
    const seenParams = new Set();
    for (const p of opLevel) {
      const key = `${p.in}:${p.name}`;
      if (seenParams.has(key)) problem(where, `parameter ${p.name} (in ${p.in}) declared twice`);
      seenParams.add(key);
    }
    const effective = new Map();
    for (const p of [...pathLevel, ...opLevel]) effective.set(`${p.in}:${p.name}`, p);
    for (const name of templateParams) {
      const p = effective.get(`path:${name}`);
      if (!p) problem(where, `path parameter {${name}} is not declared`);
      else if (p.required !== true) problem(where, `path parameter {${name}} must have required: true`);
    }
    for (const p of effective.values()) {
      if (p.in === "path" && !templateParams.includes(p.name)) problem(where, `path parameter "${p.name}" does not appear in the path`);
    }

    const responses = op.responses ?? {};
    const codes = Object.keys(responses);
    if (!codes.some((c) => /^2/.test(c))) problem(where, "declares no 2xx response");
    if (!("500" in responses)) problem(where, "does not declare 500 (internal)");
    if (op.requestBody) {
      for (const c of ["400", "413", "415"]) {
        if (!(c in responses)) problem(where, `takes a body but does not declare ${c}`);
      }
    }
    if (templateParams.includes("id") && !("404" in responses)) problem(where, "takes a shape id but does not declare 404");
    for (const code of codes) {
      const r = safeDeref(responses[code], `${where} ${code}`);
      if (!r) continue;
      if (/^[45]/.test(code)) {
        const s = r.content?.["application/json"]?.schema;
        if (schemaRefName(s) !== "error") problem(where, `response ${code} must have application/json content with $ref schemas/error.json`);
      }
      for (const [type, media] of Object.entries(r.content ?? {})) {
        if (type === "application/octet-stream" && !/little-endian/i.test(media.schema?.description ?? "")) {
          problem(where, `response ${code}: the application/octet-stream schema must describe the binary layout`);
        }
      }
    }
    for (const [type, media] of Object.entries(op.requestBody?.content ?? {})) {
      if (type === "application/octet-stream" && !/little-endian/i.test(media.schema?.description ?? "")) {
        problem(where, "request body: the application/octet-stream schema must describe the binary layout");
      }
    }
  }
}
if (operationCount === 0) problem(rel(openapiFile), "declares no operations");

finish(
  `${rel(openapiFile)}: valid OpenAPI ${doc.openapi} (${Object.keys(doc.paths ?? {}).length} paths, ` +
    `${operationCount} operations); ${schemas.size} schemas compile under draft 2020-12 and are all used; all $refs resolve`,
);
