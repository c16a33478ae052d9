// The page's handles, the edits made to them and their JSON for the API.
//
// Handles are plain data, so that the history can copy them (structuredClone):
//   {pins:  [{point: [x, y], target: [x, y], rotate: degrees, depth}],
//    bones: [{restFrom: [x, y], restTo: [x, y], from: [x, y], to: [x, y]}]}
// in mesh units, y down. A pin holds the point of the rest shape that was
// clicked (`point`, what the page sends), and takes it to `target`. Under
// the methods that turn pins it also turns by `rotate` about that point
// (clockwise on screen, y being down: the same number is counter-clockwise
// in the shape's y-up frame, the server's convention). Its `depth` says which
// part is drawn on top where the shape overlaps itself (depth.js: larger on
// top). A bone is a segment
// whose root `from` and tip `to` move from their rest points.
//
// What the server says of a pin is kept apart from it, since it depends on
// the set-up: the pin methods hold the point itself ({vertex} when it lies
// on a vertex, else {triangle, barycentric}), LBS snaps it to a vertex
// ({rest, vertex}, `rest` being that vertex's rest position).
//
// A grip is what the pointer or the keyboard takes hold of: a pin,
// {kind: 'pin', index}, or one end of a bone, {kind: 'bone', index, end:
// 'from' | 'to'}. The edits below change the handles in place. No DOM.
import { distance } from './geometry.js';

/// Whether two grips (or nulls) are the same grip; false when either is null.
export const sameGrip = (a, b) => Boolean(a && b) && a.kind === b.kind && a.index === b.index && a.end === b.end;

/// Every grip in order: the pins, then the root and the tip of each bone.
export function allGrips({ pins, bones }) {
  const grips = pins.map((_, index) => ({ kind: 'pin', index }));
  bones.forEach((_, index) => grips.push({ kind: 'bone', index, end: 'from' }, { kind: 'bone', index, end: 'to' }));
  return grips;
}

/// The grip after `grip` in the order of allGrips, the last one wrapping to
/// the first; the first when `grip` is null or not among them; null when
/// there are no grips.
export function nextGrip(handles, grip) {
  const grips = allGrips(handles);
  if (!grips.length) return null;
  return grips[(grips.findIndex((g) => sameGrip(g, grip)) + 1) % grips.length];
}

/// Where a grip is now (mesh units).
export const gripPoint = ({ pins, bones }, grip) => (grip.kind === 'pin' ? pins[grip.index].target : bones[grip.index][grip.end]);

/// The rest length of a bone.
export const restLength = (bone) => distance(bone.restFrom, bone.restTo);

/// Without stretching a bone keeps its rest length, as the server's
/// transform does: the tip is put on the line from `from` towards `toward`,
/// or at `fallback` when `toward` is `from` itself.
function rigidTip(from, toward, length, fallback) {
  const d = distance(from, toward);
  if (d === 0) return fallback;
  return [from[0] + ((toward[0] - from[0]) * length) / d, from[1] + ((toward[1] - from[1]) * length) / d];
}

/// A point as a key: its two coordinates, exactly.
export const pointKey = (p) => `${p[0]},${p[1]}`;

/// Pins the rest point `point`, now drawn at `target` (both copied),
/// unturned, at depth 0; a point already pinned keeps its pin. Returns {index, added}:
/// the index of the point's pin and whether it is new.
export function addPin(handles, point, target) {
  const existing = handles.pins.findIndex((pin) => pointKey(pin.point) === pointKey(point));
  if (existing >= 0) return { index: existing, added: false };
  handles.pins.push({ point: [...point], target: [...target], rotate: 0, depth: 0 });
  return { index: handles.pins.length - 1, added: true };
}

/// Where a resolved pin ({vertex, rest} or {point, rest, triangle,
/// barycentric}, as PUT /pins and GET /shapes/{id} give them) is in the
/// pose (#V×2) of the mesh (triangles #F×3).
export function posedPin(pin, pose, triangles) {
  if (Number.isInteger(pin.triangle) && Array.isArray(pin.barycentric)) {
    const tri = triangles[pin.triangle];
    return [0, 1].map((k) => tri.reduce((s, v, i) => s + pin.barycentric[i] * pose[v][k], 0));
  }
  return Number.isInteger(pin.vertex) ? [...pose[pin.vertex]] : [...pin.rest];
}

/// What the server says of a pin that it holds exactly, from a resolved
/// pin of PUT /pins or GET /shapes/{id}: {vertex} or {triangle, barycentric}.
export const heldOf = (r) => (Number.isInteger(r.triangle) && Array.isArray(r.barycentric)
  ? { triangle: r.triangle, barycentric: [...r.barycentric] } : { vertex: r.vertex });

/// A session's resolved pins (GET /shapes/{id} `pins`) as the page's, on
/// the session's `pose`, unturned (the server keeps no rotations), at
/// `depths[i]` (0 when not given); what the server said of each goes into
/// `held` (a Map by pointKey of the point).
export function pinsFromSession(resolved, pose, triangles, held, depths = []) {
  return resolved.map((r, i) => {
    const point = r.point || r.rest;
    held.set(pointKey(point), heldOf(r));
    return { point: [...point], target: posedPin(r, pose, triangles), rotate: 0, depth: depths[i] || 0 };
  });
}

/// Adds a bone {restFrom, restTo, from, to}; one that may not stretch has its
/// tip brought to its rest length along from → to. Returns its index.
export function addBone(handles, { restFrom, restTo, from, to }, stretch) {
  const bone = { restFrom, restTo, from, to };
  if (!stretch) bone.to = rigidTip(bone.from, bone.to, restLength(bone), bone.to);
  handles.bones.push(bone);
  return handles.bones.length - 1;
}

/// Removes the handle of a grip: a pin, or the whole bone of either end.
export function removeHandle(handles, grip) {
  if (grip.kind === 'pin') handles.pins.splice(grip.index, 1);
  else handles.bones.splice(grip.index, 1);
}

/// Moves a grip to p (mesh units). A pin's target goes to p. A bone that
/// may stretch moves the end taken alone; a rigid one moves whole with its
/// root, and swings about its root with its tip, keeping its rest length.
export function moveGrip(handles, grip, p, stretch) {
  if (grip.kind === 'pin') {
    handles.pins[grip.index].target = [...p];
    return;
  }
  const bone = handles.bones[grip.index];
  if (stretch) {
    bone[grip.end] = [...p];
  } else if (grip.end === 'from') {
    const d = [p[0] - bone.from[0], p[1] - bone.from[1]];
    bone.from = [...p];
    bone.to = [bone.to[0] + d[0], bone.to[1] + d[1]];
  } else {
    bone.to = rigidTip(bone.from, p, restLength(bone), bone.to);
  }
}

/// Turns a grip's handle by `degrees` (clockwise on screen, y being down):
/// a pin's rotation, kept in [-180, 180); a bone's tip about its root.
export function turnGrip(handles, grip, degrees) {
  if (grip.kind === 'pin') {
    const pin = handles.pins[grip.index];
    pin.rotate = ((((pin.rotate || 0) + degrees + 180) % 360) + 360) % 360 - 180;
    return;
  }
  const bone = handles.bones[grip.index];
  const a = (degrees * Math.PI) / 180;
  const d = [bone.to[0] - bone.from[0], bone.to[1] - bone.from[1]];
  bone.to = [bone.from[0] + Math.cos(a) * d[0] - Math.sin(a) * d[1],
             bone.from[1] + Math.sin(a) * d[0] + Math.cos(a) * d[1]];
}

/// Puts every handle back at rest: pins on their points, unturned; bones
/// on their rest segments.
export function resetHandles({ pins, bones }) {
  for (const pin of pins) {
    pin.target = [...pin.point];
    pin.rotate = 0;
  }
  for (const bone of bones) {
    bone.from = [...bone.restFrom];
    bone.to = [...bone.restTo];
  }
}

/// Brings every bone's tip back to its rest length, along its direction
/// (for bones that stop stretching).
export function keepBoneLengths({ bones }) {
  for (const bone of bones) bone.to = rigidTip(bone.from, bone.to, restLength(bone), bone.to);
}

/// Names the pin set: which points are pinned, in order (not where to).
export const pinSetKey = ({ pins }) => pins.map((p) => pointKey(p.point)).join(';');

/// Names the handle set: the pinned points and where the bones rest, in
/// order (not where the handles are now).
export const handleSetKey = ({ pins, bones }) =>
  JSON.stringify([pins.map((p) => p.point), bones.map((b) => [b.restFrom, b.restTo])]);

// ---- JSON for the API (proto/openapi.json) -----------------------------------

/// The pins of PUT /pins: [{point}], the points clicked.
export const pinsJson = ({ pins }) => pins.map((p) => ({ point: p.point }));

/// The targets of a pin method's POST /deform: one per pin, [x, y]; with
/// `turns` (a method that turns pins) a turned pin is {position: [x, y],
/// angle: degrees} instead, so that unturned pins are sent as before.
export const targetsJson = ({ pins }, { turns = false } = {}) =>
  pins.map((p) => (turns && p.rotate ? { position: p.target, angle: p.rotate } : p.target));

/// The targets of a pin method's binary POST /deform: {targets:
/// Float32Array x0 y0 x1 y1 ..., angles: the query's comma-separated
/// degrees, empty for an unturned pin, or null when none turns (or not
/// `turns`)}.
export function targetsBlock({ pins }, { turns = false } = {}) {
  const targets = new Float32Array(pins.length * 2);
  pins.forEach((p, i) => {
    targets[2 * i] = p.target[0];
    targets[2 * i + 1] = p.target[1];
  });
  const turned = turns && pins.some((p) => p.rotate);
  return { targets, angles: turned ? pins.map((p) => (p.rotate ? String(p.rotate) : '')).join(',') : null };
}

/// The handles of PUT /handles, at rest: the pins as points, then the bones.
export const handlesJson = ({ pins, bones }) => [
  ...pins.map((p) => ({ type: 'point', point: p.point })),
  ...bones.map((b) => ({ type: 'bone', from: b.restFrom, to: b.restTo })),
];

/// A pin's LBS transform. The server turns a point handle about its rest
/// point `centre` (the vertex it snapped the pin to) and then translates
/// it; the translation is chosen so that the transform takes the clicked
/// point itself onto its target: T(x) = R(x − c) + c + t with T(point) =
/// target, t = target − c − R(point − c).
function pointTransform(pin, centre = pin.point) {
  const a = ((pin.rotate || 0) * Math.PI) / 180;
  const d = [pin.point[0] - centre[0], pin.point[1] - centre[1]];
  const turned = [Math.cos(a) * d[0] - Math.sin(a) * d[1], Math.sin(a) * d[0] + Math.cos(a) * d[1]];
  const translate = [pin.target[0] - centre[0] - turned[0], pin.target[1] - centre[1] - turned[1]];
  return pin.rotate ? { translate, rotate: pin.rotate } : { translate };
}

/// The transforms of an LBS POST /deform, in the order of handlesJson;
/// `centres[i]` is the rest point the server snapped pin i to (its point
/// when unknown).
export const transformsJson = ({ pins, bones }, stretch, centres = []) => [
  ...pins.map((p, i) => pointTransform(p, centres[i])),
  ...bones.map((b) => ({ from: b.from, to: b.to, stretch })),
];
