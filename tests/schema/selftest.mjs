#!/usr/bin/env node
// Shows that the two validators can fail: validate_responses.mjs accepts the
// fixtures in fixtures/valid and rejects each one in fixtures/invalid and an
// empty folder; validate_openapi.mjs accepts an untouched copy of proto/ and
// rejects copies broken in one way each.

import { test } from "node:test";
import assert from "node:assert/strict";
import { spawnSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { HERE, DEFAULT_OPENAPI } from "./common.mjs";

const PROTO = path.dirname(DEFAULT_OPENAPI);
const FIXTURES = path.join(HERE, "fixtures");
const jsonFiles = (dir) => fs.readdirSync(dir).filter((f) => f.endsWith(".json")).sort();

function run(script, ...args) {
  const r = spawnSync(process.execPath, [path.join(HERE, script), ...args], { encoding: "utf8" });
  return { status: r.status, out: r.stdout, err: r.stderr, all: r.stdout + r.stderr };
}
const lastLine = (s) => s.trimEnd().split("\n").pop();

function tempDir(t) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), "deform-schema-selftest-"));
  t.after(() => fs.rmSync(dir, { recursive: true, force: true }));
  return dir;
}

test("validate_responses accepts the valid fixtures", () => {
  const n = jsonFiles(path.join(FIXTURES, "valid")).length;
  assert.ok(n >= 2, "fixtures/valid holds the valid examples");
  const r = run("validate_responses.mjs", path.join(FIXTURES, "valid"));
  assert.equal(r.status, 0, r.all);
  assert.equal(lastLine(r.out), `${n} passed, 0 failed`);
});

test("validate_responses rejects each invalid fixture on its own", (t) => {
  const invalid = jsonFiles(path.join(FIXTURES, "invalid"));
  assert.ok(invalid.length >= 1, "fixtures/invalid holds the invalid examples");
  for (const f of invalid) {
    const dir = tempDir(t);
    fs.copyFileSync(path.join(FIXTURES, "invalid", f), path.join(dir, f));
    const r = run("validate_responses.mjs", dir);
    assert.notEqual(r.status, 0, `${f} was accepted:\n${r.all}`);
    assert.equal(lastLine(r.out), "0 passed, 1 failed", r.all);
    assert.match(r.out, new RegExp(`^FAIL .*${f.replace(/\./g, "\\.")}: `, "m"));
  }
});

test("validate_responses counts a mixed folder", (t) => {
  const dir = tempDir(t);
  const valid = jsonFiles(path.join(FIXTURES, "valid"));
  const invalid = jsonFiles(path.join(FIXTURES, "invalid"));
  for (const f of valid) fs.copyFileSync(path.join(FIXTURES, "valid", f), path.join(dir, `v_${f}`));
  for (const f of invalid) fs.copyFileSync(path.join(FIXTURES, "invalid", f), path.join(dir, `i_${f}`));
  const r = run("validate_responses.mjs", dir);
  assert.equal(r.status, 1, r.all);
  assert.equal(lastLine(r.out), `${valid.length} passed, ${invalid.length} failed`);
  assert.equal(r.out.split("\n").filter((l) => l.startsWith("FAIL ")).length, invalid.length);
});

test("validate_responses fails when there is nothing to check", (t) => {
  const empty = tempDir(t);
  fs.writeFileSync(path.join(empty, "notes.txt"), "not a dump\n");
  const r = run("validate_responses.mjs", empty);
  assert.notEqual(r.status, 0, r.all);
  assert.match(r.err, /no \*\.json dump/);
  const missing = run("validate_responses.mjs", path.join(empty, "absent"));
  assert.notEqual(missing.status, 0, missing.all);
});

// Copies proto/ to a temp folder, lets edit() break it, and runs validate_openapi.mjs on the copy.
function openapiOnBrokenCopy(t, edit) {
  const dir = tempDir(t);
  fs.cpSync(PROTO, dir, { recursive: true });
  const patch = (rel, fn) => {
    const file = path.join(dir, rel);
    const value = JSON.parse(fs.readFileSync(file, "utf8"));
    fs.writeFileSync(file, JSON.stringify(fn(value) ?? value, null, 2));
  };
  edit(patch, dir);
  return run("validate_openapi.mjs", path.join(dir, "openapi.json"));
}

test("validate_openapi accepts an untouched copy of proto/", (t) => {
  const r = openapiOnBrokenCopy(t, () => {});
  assert.equal(r.status, 0, r.all);
});

const breakages = {
  "a schema $ref to a missing file": [
    (patch) => patch("schemas/deform_request.json", (s) => void (s.properties.targets.$ref = "vertex.json")),
    /vertex\.json/,
  ],
  "a dangling fragment": [
    (patch) => patch("schemas/shape.json", (s) => void (s.properties.id.$ref = "#/$defs/shapeid")),
    /#\/\$defs\/shapeid/,
  ],
  "a misspelt keyword (Ajv strict mode)": [
    (patch) => patch("schemas/health.json", (s) => void (s.properties.sessions.minimun = 0)),
    /minimun/,
  ],
  "a misspelt required member": [
    (patch) => patch("schemas/deform_response.json", (s) => void s.required.push("converge")),
    /required "converge"/,
  ],
  "an example that contradicts its schema": [
    (patch) => patch("schemas/health.json", (s) => void (s.examples[0].sessions = -1)),
    /examples\/0 does not validate/,
  ],
  "an OpenAPI structure error (swagger-parser)": [
    (patch) => patch("openapi.json", (d) => void delete d.paths["/healthz"].get.responses["200"].description),
    /swagger-parser/,
  ],
  "a message schema the document does not reference": [
    (patch) => patch("openapi.json", (d) => void delete d.components.schemas.vertices),
    /vertices\.json is not referenced/,
  ],
  "an undeclared path parameter": [
    (patch) => patch("openapi.json", (d) => void delete d.paths["/v1/shapes/{id}"].parameters),
    /path parameter \{id\} is not declared/,
  ],
  "an error response without the error schema": [
    (patch) => patch("openapi.json", (d) => void (d.components.responses.Conflict.content["application/json"].schema = { type: "object" })),
    /409 must have application\/json content with \$ref schemas\/error\.json/,
  ],
  "a closed response object": [
    (patch) => patch("schemas/pins_response.json", (s) => void (s.additionalProperties = false)),
    /additionalProperties: false/,
  ],
  "an open request object": [
    (patch) => patch("schemas/pins_request.json", (s) => void delete s.$defs.pin.additionalProperties),
    /\/\$defs\/pin: an object of a request schema must say additionalProperties: false/,
  ],
  "a missing schema file": [(patch, dir) => fs.rmSync(path.join(dir, "schemas", "mesh.json")), /mesh\.json/],
};
for (const [what, [edit, expected]] of Object.entries(breakages)) {
  test(`validate_openapi rejects ${what}`, (t) => {
    const r = openapiOnBrokenCopy(t, edit);
    assert.notEqual(r.status, 0, `accepted:\n${r.all}`);
    assert.match(r.err, expected);
  });
}
