// The page's handles, the edits made to them and their JSON for the API.
//
// Handles are plain data, so that the history can copy them (structuredClone):
//   {pins:  [{point: [x, y], rest: [x, y], target: [x, y], rotate: degrees,
//             fresh?, vertex?, triangle?, barycentric?}],
//    bones: [{restFrom: [x, y], restTo: [x, y], from: [x, y], to: [x, y]}]}
// in mesh units, y down. A pin holds the point of the rest shape that was
// clicked (`point`, what the page sends); the server answers with the rest
// point it holds (`rest`: that point, or the vertex it snapped it to, with
// `vertex`, or its `triangle` and `barycentric` coordinates), which
// applyResolutions copies in. Under the methods that turn pins it also turns
// by `rotate` about its rest point (clockwise on screen, y being down: the
// same number is counter-clockwise in the shape's y-up frame, the server's
// convention). A pin is `fresh` from its click until it is first moved or
// turned. A bone is a segment whose root `from` and tip `to` move from their
// rest points.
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
/// unturned and fresh; a point already pinned keeps its pin. Returns
/// {index, added}: the index of the point's pin and whether it is new.
export function addPin(handles, point, target) {
  const existing = handles.pins.findIndex((pin) => pointKey(pin.point) === pointKey(point));
  if (existing >= 0) return { index: existing, added: false };
  handles.pins.push({ point: [...point], rest: [...point], target: [...target], rotate: 0, fresh: true });
  return { index: handles.pins.length - 1, added: true };
}

/// Copies the server's answers for the pins in: `resolutions` maps a
/// pointKey of a pin's `point` to {rest, vertex?, triangle?, barycentric?,
/// delta}, where `delta` is how far the held point is drawn from the clicked
/// one; a fresh pin's target moves by it, so that a click does not move the
/// shape. Returns whether any pin changed. O(#pins).
export function applyResolutions({ pins }, resolutions) {
  let changed = false;
  for (const pin of pins) {
    const r = resolutions.get(pointKey(pin.point));
    if (!r) continue;
    if (pointKey(pin.rest) !== pointKey(r.rest) || pin.fresh) changed = true;
    pin.rest = [...r.rest];
    for (const k of ['vertex', 'triangle', 'barycentric']) {
      if (r[k] !== undefined) pin[k] = structuredClone(r[k]);
      else delete pin[k];
    }
    if (pin.fresh) {
      pin.target = [pin.target[0] + r.delta[0], pin.target[1] + r.delta[1]];
      delete pin.fresh;
    }
  }
  return changed;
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

/// A session's resolved pins (GET /shapes/{id} `pins`) as the page's, on
/// the session's `pose`, unturned (the server keeps no rotations); what the
/// server said of each goes into `resolutions` (see applyResolutions).
export function pinsFromSession(resolved, pose, triangles, resolutions) {
  return resolved.map((r) => {
    const point = r.point || r.rest;
    const said = { rest: r.rest, delta: [0, 0] };
    const pin = { point: [...point], rest: [...r.rest], target: posedPin(r, pose, triangles), rotate: 0 };
    for (const k of ['vertex', 'triangle', 'barycentric']) {
      if (r[k] === undefined) continue;
      said[k] = r[k];
      pin[k] = structuredClone(r[k]);
    }
    resolutions.set(pointKey(point), said);
    return pin;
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
    delete handles.pins[grip.index].fresh;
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
    delete pin.fresh;
    return;
  }
  const bone = handles.bones[grip.index];
  const a = (degrees * Math.PI) / 180;
  const d = [bone.to[0] - bone.from[0], bone.to[1] - bone.from[1]];
  bone.to = [bone.from[0] + Math.cos(a) * d[0] - Math.sin(a) * d[1],
             bone.from[1] + Math.sin(a) * d[0] + Math.cos(a) * d[1]];
}

/// Puts every handle back at rest: pins on their rest points, unturned;
/// bones on their rest segments.
export function resetHandles({ pins, bones }) {
  for (const pin of pins) {
    pin.target = [...pin.rest];
    pin.rotate = 0;
    delete pin.fresh;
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

/// The handles of PUT /handles, at rest: the pins as points, then the bones.
export const handlesJson = ({ pins, bones }) => [
  ...pins.map((p) => ({ type: 'point', point: p.point })),
  ...bones.map((b) => ({ type: 'bone', from: b.restFrom, to: b.restTo })),
];

/// A pin's LBS transform: a translation onto its target, turned by its
/// rotation about its rest point when it has one.
function pointTransform(pin) {
  if (!pin.rotate) return { target: pin.target };
  return { translate: [pin.target[0] - pin.rest[0], pin.target[1] - pin.rest[1]], rotate: pin.rotate };
}

/// The transforms of an LBS POST /deform, in the order of handlesJson.
export const transformsJson = ({ pins, bones }, stretch) => [
  ...pins.map(pointTransform),
  ...bones.map((b) => ({ from: b.from, to: b.to, stretch })),
];
