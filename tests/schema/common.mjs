// Shared helpers of the wire-format checks: locating proto/, loading the JSON
// Schemas into one Ajv (draft 2020-12) instance so that their relative $refs
// resolve, and matching request paths against the OpenAPI path templates.

import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import Ajv2020 from "ajv/dist/2020.js";
import addFormatsModule from "ajv-formats";

const addFormats = addFormatsModule.default ?? addFormatsModule;

export const HERE = path.dirname(fileURLToPath(import.meta.url));
export const DEFAULT_OPENAPI = path.resolve(HERE, "../../proto/openapi.json");

/// The message schemas of the wire format; proto/schemas holds exactly these.
export const SCHEMA_NAMES = Object.freeze([
  "error",
  "mesh",
  "vertices",
  "health",
  "create_shape_request",
  "create_shape_response",
  "shape",
  "shape_list",
  "pins_request",
  "pins_response",
  "deform_request",
  "deform_response",
  "handles_request",
  "handles_response",
  "job_accepted",
  "job",
  "weights_response",
  "render_request",
  "pose_request",
  "pose_response",
  "pose_list",
  "interpolate_request",
  "interpolate_response",
]);

/// Schemas of bodies the server sends; clients must tolerate extra members there.
export const RESPONSE_SCHEMAS = Object.freeze([
  "error",
  "health",
  "create_shape_response",
  "shape",
  "shape_list",
  "pins_response",
  "deform_response",
  "handles_response",
  "job_accepted",
  "job",
  "weights_response",
  "pose_response",
  "pose_list",
  "interpolate_response",
]);

/// Schemas used inside both requests and responses: neither open nor closed by
/// themselves (a request that uses one closes it where it refers to it).
export const SHARED_SCHEMAS = Object.freeze(["mesh", "vertices"]);

export const HTTP_METHODS = Object.freeze(["get", "put", "post", "delete", "options", "head", "patch", "trace"]);

export class LoadError extends Error {}

/// Reads and parses a JSON file; throws LoadError naming the file on failure.
export function loadJson(file) {
  let text;
  try {
    text = fs.readFileSync(file, "utf8");
  } catch (e) {
    throw new LoadError(`${file}: cannot read (${e.code ?? e.message})`);
  }
  try {
    return JSON.parse(text);
  } catch (e) {
    throw new LoadError(`${file}: not valid JSON (${e.message})`);
  }
}

/// A fresh Ajv for draft 2020-12 in strict mode, with the standard formats.
/// strictRequired is off because Ajv looks for the properties of a "required"
/// only in the same subschema, which rejects the oneOf [{required: [a]}, ...]
/// idiom; validate_openapi.mjs checks required names against the parent instead.
export function newAjv() {
  const ajv = new Ajv2020({ allErrors: true, strict: true, strictRequired: false, allowUnionTypes: true });
  addFormats(ajv);
  return ajv;
}

/// Loads every proto/schemas/*.json file and adds it to one Ajv under its $id
/// (the file name), so that "vertices.json" and "shape.json#/$defs/..." resolve.
/// @return {ajv, schemas: Map<name, schema>, files: string[] (file names found)}
export function loadSchemas(schemaDir) {
  let files;
  try {
    files = fs.readdirSync(schemaDir).filter((f) => f.endsWith(".json")).sort();
  } catch (e) {
    throw new LoadError(`${schemaDir}: cannot list schema directory (${e.code ?? e.message})`);
  }
  const ajv = newAjv();
  const schemas = new Map();
  for (const f of files) {
    const schema = loadJson(path.join(schemaDir, f));
    schemas.set(f.replace(/\.json$/, ""), schema);
    ajv.addSchema(schema, f);
  }
  return { ajv, schemas, files };
}

/// One-line rendering of Ajv errors: "/path message {params}; ...".
export function formatAjvErrors(errors) {
  return (errors ?? [])
    .map((e) => {
      const where = e.instancePath === "" ? "(root)" : e.instancePath;
      const params = Object.keys(e.params ?? {}).length ? ` ${JSON.stringify(e.params)}` : "";
      return `${where} ${e.message}${params}`;
    })
    .join("; ");
}

/// RFC 6901 lookup; returns undefined when the pointer does not resolve.
export function getPointer(root, pointer) {
  if (pointer === "") return root;
  if (!pointer.startsWith("/")) return undefined;
  let node = root;
  for (const raw of pointer.slice(1).split("/")) {
    let key;
    try {
      key = decodeURIComponent(raw).replace(/~1/g, "/").replace(/~0/g, "~");
    } catch {
      return undefined;
    }
    if (node === null || typeof node !== "object" || !Object.prototype.hasOwnProperty.call(node, key)) {
      return undefined;
    }
    node = node[key];
  }
  return node;
}

/// Follows local "#/..." references inside the OpenAPI document (components).
export function derefLocal(doc, obj, seen = new Set()) {
  while (obj && typeof obj === "object" && typeof obj.$ref === "string" && obj.$ref.startsWith("#")) {
    if (seen.has(obj.$ref)) throw new LoadError(`circular local $ref ${obj.$ref}`);
    seen.add(obj.$ref);
    const target = getPointer(doc, obj.$ref.slice(1));
    if (target === undefined) throw new LoadError(`unresolved $ref ${obj.$ref}`);
    obj = target;
  }
  return obj;
}

/// Name of the message schema that a Schema Object of the document refers to
/// ("schemas/deform_request.json" -> "deform_request"), or null.
export function schemaRefName(schema) {
  if (!schema || typeof schema.$ref !== "string") return null;
  const m = /^(?:\.\/)?schemas\/([A-Za-z0-9_]+)\.json$/.exec(schema.$ref);
  return m ? m[1] : null;
}

/// Matches a concrete request path ("/v1/shapes/ab12/deform?dtype=float32")
/// against the document's path templates; literal segments win over
/// parameters ("/v1/openapi.json" over a hypothetical "/v1/{file}").
/// @return {template, item} or null
export function matchPath(doc, rawPath) {
  const p = rawPath.split(/[?#]/)[0];
  const segs = p.split("/");
  let best = null;
  for (const [template, item] of Object.entries(doc.paths ?? {})) {
    const tsegs = template.split("/");
    if (tsegs.length !== segs.length) continue;
    let literal = 0;
    let ok = true;
    for (let i = 0; i < tsegs.length && ok; i++) {
      // A parameter may have a literal suffix in its segment: "{j}.png".
      const param = /^\{[^}]+\}(.*)$/.exec(tsegs[i]);
      if (param) {
        const suffix = param[1];
        ok = segs[i].length > suffix.length && segs[i].endsWith(suffix);
      } else {
        ok = tsegs[i] === segs[i];
        literal++;
      }
    }
    if (ok && (!best || literal > best.literal)) best = { template, item, literal };
  }
  return best ? { template: best.template, item: best.item } : null;
}

/// The response object declared for a status: the exact code, else "4XX"-style, else "default".
export function declaredResponse(doc, operation, status) {
  const responses = operation.responses ?? {};
  const s = String(status);
  const key = [s, `${s[0]}XX`, `${s[0]}xx`, "default"].find((k) => k in responses);
  return key === undefined ? null : { key, response: derefLocal(doc, responses[key]) };
}
