// Thin client for the deform-server HTTP API (see proto/openapi.json).
// Every failure becomes an ApiError carrying the server's {code, message, field}.

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

async function errorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // Not the JSON error shape (e.g. a proxy's HTML page): fall back to the status line.
  }
  const e = body && body.error;
  if (e && typeof e.message === 'string') return new ApiError(response.status, e.code, e.message, e.field);
  return new ApiError(response.status, 'http_' + response.status, `${response.status} ${response.statusText}`.trim());
}

// A server started with --api-key wants `Authorization: Bearer <key>` on
// every /v1 request. The page takes the key from its address once
// (http://host/#key=...), keeps it for the tab and drops it from the address.
const KEY_ITEM = 'deform-api-key';
{
  const hash = new URLSearchParams(window.location.hash.slice(1));
  const fromHash = hash.get('key');
  if (fromHash) {
    sessionStorage.setItem(KEY_ITEM, fromHash);
    hash.delete('key');
    const rest = hash.toString();
    window.history.replaceState(null, '', window.location.pathname + window.location.search + (rest ? '#' + rest : ''));
  }
}

/// The headers of an API request: `headers` plus the key, when there is one.
function withKey(headers = {}) {
  const key = sessionStorage.getItem(KEY_ITEM);
  return key ? { ...headers, Authorization: `Bearer ${key}` } : headers;
}

/// Fetches `path` with `init` (the key added to its headers); resolves to
/// the response when it is a success, rejects with ApiError otherwise.
async function send(path, init = {}) {
  let response;
  try {
    response = await fetch(path, { ...init, headers: withKey(init.headers) });
  } catch (err) {
    throw new ApiError(0, 'network', `The server could not be reached (${err.message}).`);
  }
  if (!response.ok) throw await errorFrom(response);
  return response;
}

/// Sends one request; resolves to {status, body} with the parsed JSON body, rejects with ApiError.
export async function request(method, path, body) {
  const init = { method, headers: { Accept: 'application/json' } };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const response = await send(path, init);
  return { status: response.status, body: response.status === 204 ? null : await response.json() };
}

const shapePath = (id) => `/v1/shapes/${encodeURIComponent(id)}`;

// A server that does not list shapes (403 on GET /v1/shapes: no API key and
// not on loopback) leaves the page the shapes it knows: the server's sample,
// the one named in the address (#shape=<id>), and the ones this browser
// created or opened, remembered in localStorage (newest first).
const KNOWN_ITEM = 'deform-known-shapes';
const KNOWN_MAX = 20;
const knownShapes = () => {
  try {
    const ids = JSON.parse(localStorage.getItem(KNOWN_ITEM) || '[]');
    return Array.isArray(ids) ? ids.filter((id) => typeof id === 'string') : [];
  } catch {
    return [];
  }
};
const setKnownShapes = (ids) => localStorage.setItem(KNOWN_ITEM, JSON.stringify(ids.slice(0, KNOWN_MAX)));
export const rememberShape = (id) => setKnownShapes([id, ...knownShapes().filter((k) => k !== id)]);
const forgetShape = (id) => setKnownShapes(knownShapes().filter((k) => k !== id));
{
  const fromHash = new URLSearchParams(window.location.hash.slice(1)).get('shape');
  if (fromHash) rememberShape(fromHash);
}
/// The shape named in the page's address (#shape=<id>), or null.
export const addressedShape = () => new URLSearchParams(window.location.hash.slice(1)).get('shape');

const summaryOf = (shape) => ({ id: shape.id, name: shape.name, vertex_count: shape.mesh.vertices.length });

/// The shapes to offer: all of the server's, or, when it does not list them, the known ones.
export async function listShapes() {
  try {
    return (await request('GET', '/v1/shapes')).body.shapes;
  } catch (err) {
    if (!(err instanceof ApiError) || err.status !== 403) throw err;
  }
  const shapes = [];
  try {
    shapes.push(summaryOf((await request('GET', '/v1/sample')).body));
  } catch (err) {
    if (!(err instanceof ApiError) || err.status !== 404) throw err;
  }
  for (const id of knownShapes()) {
    if (shapes.some((s) => s.id === id)) continue;
    try {
      shapes.push(summaryOf((await request('GET', shapePath(id))).body));
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 404) throw err;
      forgetShape(id); // deleted, or expired
    }
  }
  return shapes;
}
export const getShape = async (id) => (await request('GET', shapePath(id))).body;
export const createShape = async (payload) => {
  const created = (await request('POST', '/v1/shapes', payload)).body;
  rememberShape(created.id);
  return created;
};
export const setPins = async (id, pins) => (await request('PUT', shapePath(id) + '/pins', { pins })).body;
export const deform = async (id, payload) => (await request('POST', shapePath(id) + '/deform', payload)).body;
/// Resolves to {status: 200, body: handles response} or {status: 202, body: {job}}.
export const setHandles = (id, handles) => request('PUT', shapePath(id) + '/handles', { handles });
/// Stores `vertices` (#V×2) as the shape's pose `name`; resolves to {name, vertices}.
export const storePose = async (id, name, vertices) =>
  (await request('POST', shapePath(id) + '/poses', { name, vertices })).body;
/// The names of the shape's stored poses, sorted; resolves to [name].
export const listPoses = async (id) => (await request('GET', shapePath(id) + '/poses')).body.poses.map((p) => p.name);
/// The stored pose `name`; resolves to {name, vertices}.
export const getPose = async (id, name) => (await request('GET', `${shapePath(id)}/poses/${encodeURIComponent(name)}`)).body;
/// Deletes the stored pose `name`.
export const deletePose = (id, name) => request('DELETE', `${shapePath(id)}/poses/${encodeURIComponent(name)}`);
/// Frames between two poses: `payload` is {from, to, t, method}; resolves to {method, frames, timing_ms}.
export const interpolate = async (id, payload) => (await request('POST', shapePath(id) + '/interpolate', payload)).body;
export const getJob = async (jobId) => (await request('GET', `/v1/jobs/${encodeURIComponent(jobId)}`)).body;

/// Creates a shape from a picture (a File or Blob); `params` are the mesher's
/// query parameters (density, name, ...).
export async function createShapeFromImage(file, params) {
  const query = new URLSearchParams(params).toString();
  const response = await send(`/v1/shapes?${query}`, {
    method: 'POST',
    headers: { 'Content-Type': file.type && file.type.startsWith('image/') ? file.type : 'image/png',
               Accept: 'application/json' },
    body: file,
  });
  const created = await response.json();
  rememberShape(created.id);
  return created;
}

/// Meshes a cut-out's picture again with the mesher's query parameters
/// `params` (density, expand, alpha_threshold, ...): a new shape, answered
/// as an upload plus {source, pins, kept_pins, dropped_pins}.
export async function remeshShape(id, params) {
  const query = new URLSearchParams(params).toString();
  const created = (await request('POST', `${shapePath(id)}/remesh?${query}`)).body;
  rememberShape(created.id);
  return created;
}

/// Deletes a shape and its session.
export async function deleteShape(id) {
  await request('DELETE', shapePath(id));
  forgetShape(id);
}

/// Renders a shape on the server: `members` as POST /render takes them
/// (vertices, pin_depth, background, ...); resolves to a Blob (image/png).
export async function renderPng(id, members) {
  const response = await send(`${shapePath(id)}/render`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', Accept: 'image/png' },
    body: JSON.stringify(members),
  });
  return response.blob();
}

/// A deform's float32 vertex block answer: {vertices: Float32Array, timing:
/// {solve, precompute, total}, iterations}, from its body and X- headers.
async function blockAnswer(response) {
  const header = (name) => {
    const value = response.headers.get(name);
    return value === null ? undefined : Number(value);
  };
  return {
    vertices: new Float32Array(await response.arrayBuffer()),
    timing: { solve: header('X-Solve-Ms'), precompute: header('X-Precompute-Ms'), total: header('X-Timing-Ms') },
    iterations: header('X-Iterations'),
  };
}

/// A pin method's deform with binary float32 blocks both ways: `targets` a
/// Float32Array (x0 y0 x1 y1 ...), `params` the other members as query
/// parameters (method, iterations, angles). Resolves to {vertices:
/// Float32Array, timing: {solve, precompute, total}, iterations}.
export async function deformBinary(id, targets, params) {
  const query = new URLSearchParams({ ...params, dtype: 'float32' }).toString();
  const response = await send(`${shapePath(id)}/deform?${query}`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/octet-stream', Accept: 'application/octet-stream' },
    body: targets,
  });
  return blockAnswer(response);
}

/// A deform whose answer holds only some vertices: `members` as the JSON
/// body takes them (method, targets, iterations, ...), `subset` the JSON
/// text of the vertex indices (`return_vertices`, sent as it is, so that a
/// drag builds it once). Resolves as deformBinary does, `vertices` holding
/// the subset's positions in its order.
export async function deformSubset(id, members, subset) {
  const body = JSON.stringify(members);
  const response = await send(`${shapePath(id)}/deform?dtype=float32`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', Accept: 'application/octet-stream' },
    body: `${body.slice(0, -1)},"return_vertices":${subset}}`,
  });
  return blockAnswer(response);
}

/// The picture a cut-out was made from, decoded; resolves to an ImageBitmap.
export async function shapeImage(id) {
  const response = await send(`${shapePath(id)}/image`);
  return createImageBitmap(await response.blob(), { premultiplyAlpha: 'none' });
}

/// Fetches handle j's weight heat map; resolves to a Blob (image/png).
export async function weightsImage(id, j, width) {
  const response = await send(`${shapePath(id)}/weights/${j}.png?y_up=0&width=${width}`);
  return response.blob();
}
