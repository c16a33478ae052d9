// Which handle is under a point of the canvas. Points are in CSS pixels of
// the canvas; `toScreen` takes mesh units there. A handle is hit within the
// size it is drawn at (view.js) and a few pixels of slack, whatever the zoom.
// Handles are {pins, bones} and grips as in handles.js. No DOM.
import { distance, segmentDistance } from './geometry.js';
import { allGrips, gripPoint } from './handles.js';
import { BONE_END_RADIUS, BONE_WIDTH, PIN_RADIUS, RING_RADIUS } from './view.js';

/// CSS pixels around a dot or a bone that still hit it.
export const GRIP_SLACK = 3;
/// CSS pixels from a pin's centre that hit it.
export const PIN_REACH = PIN_RADIUS + GRIP_SLACK;
/// CSS pixels from either end of a bone that hit that end (the root's dot,
/// the larger one, for both).
export const BONE_END_REACH = BONE_END_RADIUS + 1 + GRIP_SLACK;
/// CSS pixels from a bone's segment that hit the bone.
export const BONE_REACH = BONE_WIDTH / 2 + GRIP_SLACK;
/// CSS pixels on either side of the turning ring that hit it.
export const RING_REACH = 6;

/// Whether the screen point is on the turning ring drawn round the screen
/// point `centre` (within RING_REACH of its circle).
export const onRing = (centre, screen) => Math.abs(distance(centre, screen) - RING_RADIUS) <= RING_REACH;

/// The signed angle, in degrees within (-180, 180], that turns the direction
/// centre → a onto centre → b: positive clockwise on screen (y down).
export function turnAngle(centre, a, b) {
  const d = (Math.atan2(b[1] - centre[1], b[0] - centre[0]) - Math.atan2(a[1] - centre[1], a[0] - centre[0])) *
            180 / Math.PI;
  return d > 180 ? d - 360 : d <= -180 ? d + 360 : d;
}

/// The grip whose dot is nearest to the screen point `screen`, within its
/// reach (inclusive); of equally near ones the first in allGrips order
/// (pins, then bone ends); null when none is in reach. O(#pins + #bones).
export function gripAt(handles, screen, toScreen) {
  let best = null;
  let bestD = Infinity;
  for (const grip of allGrips(handles)) {
    const reach = grip.kind === 'pin' ? PIN_REACH : BONE_END_REACH;
    const d = distance(toScreen(gripPoint(handles, grip)), screen);
    if (d <= reach && d < bestD) { best = grip; bestD = d; }
  }
  return best;
}

/// The index of the first bone whose segment passes within BONE_REACH of the
/// screen point (inclusive), or -1.
export function boneAt({ bones }, screen, toScreen) {
  return bones.findIndex((b) => segmentDistance(screen, toScreen(b.from), toScreen(b.to)) <= BONE_REACH);
}

/// The grip under a screen point (gripAt), or else the nearer end of the
/// bone under it (the root when both are as near), or null.
export function handleAt(handles, screen, toScreen) {
  const grip = gripAt(handles, screen, toScreen);
  if (grip) return grip;
  const index = boneAt(handles, screen, toScreen);
  if (index < 0) return null;
  const b = handles.bones[index];
  const end = distance(toScreen(b.from), screen) <= distance(toScreen(b.to), screen) ? 'from' : 'to';
  return { kind: 'bone', index, end };
}
