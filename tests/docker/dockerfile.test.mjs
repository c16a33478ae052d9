// The Dockerfile, checked without a Docker engine: npm's dockerfilelint finds
// no issue, the image is built by the same scripts/deform.sh steps the README
// and CI use, and it runs as an unprivileged user with a volume, a port, a
// health check and a clean stop.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const dockerfile = path.join(root, 'Dockerfile');
const text = readFileSync(dockerfile, 'utf8');
// Instructions with their continuation lines joined.
const instructions = text.replace(/\\\n/g, ' ').split('\n').map((l) => l.trim())
  .filter((l) => l && !l.startsWith('#'));
const stages = [];
for (const line of instructions) {
  if (/^FROM\s/i.test(line)) stages.push([]);
  stages[stages.length - 1].push(line);
}

test('dockerfilelint finds no issue', () => {
  const bin = path.join(here, 'node_modules', '.bin', 'dockerfilelint');
  const out = execFileSync(bin, ['-o', 'json', dockerfile], { encoding: 'utf8' });
  const report = JSON.parse(out);
  const issues = report.files.flatMap((f) => f.issues);
  assert.deepEqual(issues, [], JSON.stringify(issues, null, 1));
});

test('both stages are Debian 12 slim, the build stage uses the README\'s install and build script', () => {
  assert.equal(stages.length, 2, 'a build stage and a run stage');
  for (const stage of stages) assert.match(stage[0], /^FROM debian:bookworm-slim\b/);
  const build = stages[0].join('\n');
  assert.match(build, /scripts\/deform\.sh install\b/);
  assert.match(build, /scripts\/deform\.sh build deform-server\b/);
  // The README's test command is the one CI runs.
  const ci = readFileSync(path.join(root, '.ci', 'run'), 'utf8');
  assert.match(ci, /scripts\/deform\.sh test\b/);
  assert.match(readFileSync(path.join(root, 'README.md'), 'utf8'), /scripts\/deform\.sh test/);
});

test('the image runs unprivileged, with its data volume, port, health check and stop signal', () => {
  const run = stages[1];
  const user = run.filter((l) => /^USER\s/i.test(l)).pop();
  assert.ok(user, 'a USER instruction');
  assert.doesNotMatch(user, /^USER\s+(root|0)\b/i);
  assert.ok(run.some((l) => /^VOLUME\s+\/data\b/.test(l)), 'VOLUME /data');
  assert.ok(run.some((l) => /^EXPOSE\s+8080\b/.test(l)), 'EXPOSE 8080');
  assert.ok(run.some((l) => /^HEALTHCHECK\s.*\/healthz/.test(l)), 'HEALTHCHECK on /healthz');
  assert.ok(run.some((l) => /^STOPSIGNAL\s+SIGTERM\b/.test(l)), 'STOPSIGNAL SIGTERM');
  assert.ok(run.some((l) => /DEFORM_DATA_DIR=\/data/.test(l)), 'the server stores in the volume');
  // The run stage installs the shared libraries the server links.
  for (const lib of ['libopenimageio2.4', 'libcholmod3', 'libcpp-httplib0.11', 'libgmp10'])
    assert.ok(run.join(' ').includes(lib), `${lib} is installed`);
});
