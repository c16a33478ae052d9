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

/// Sends one request; resolves to {status, body} with the parsed JSON body, rejects with ApiError.
export async function request(method, path, body) {
  const init = { method, headers: withKey({ Accept: 'application/json' }) };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new ApiError(0, 'network', `The server could not be reached (${err.message}).`);
  }
  if (!response.ok) throw await errorFrom(response);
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
  let response;
  try {
    response = await fetch(`/v1/shapes?${query}`, {
      method: 'POST',
      headers: withKey({ 'Content-Type': file.type && file.type.startsWith('image/') ? file.type : 'image/png',
                         Accept: 'application/json' }),
      body: file,
    });
  } catch (err) {
    throw new ApiError(0, 'network', `The server could not be reached (${err.message}).`);
  }
  if (!response.ok) throw await errorFrom(response);
  const created = await response.json();
  rememberShape(created.id);
  return created;
}

/// The picture a cut-out was made from, decoded; resolves to an ImageBitmap.
export async function shapeImage(id) {
  const response = await fetch(`${shapePath(id)}/image`, { headers: withKey() });
  if (!response.ok) throw await errorFrom(response);
  return createImageBitmap(await response.blob(), { premultiplyAlpha: 'none' });
}

/// Fetches handle j's weight heat map; resolves to a Blob (image/png).
export async function weightsImage(id, j, width) {
  const response = await fetch(`${shapePath(id)}/weights/${j}.png?y_up=0&width=${width}`,
                               { headers: withKey() });
  if (!response.ok) throw await errorFrom(response);
  return response.blob();
}
