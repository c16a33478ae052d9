// Undo/redo over snapshots of the handles: each snapshot is
// {pins: [{point, target, rotate}], bones: [{restFrom, restTo, from, to}]}
// (points [x, y], rotations in degrees), stored as deep copies.

const copy = (snapshot) => structuredClone(snapshot);

export class History {
  constructor(initial = { pins: [], bones: [] }) {
    this.reset(initial);
  }

  /// Forgets everything and starts again from one snapshot.
  reset(initial = { pins: [], bones: [] }) {
    this.past = [copy(initial)];
    this.future = [];
  }

  /// Records a new state; clears the redo list.
  push(snapshot) {
    this.past.push(copy(snapshot));
    this.future = [];
  }

  /// Overwrites the newest state, for a gesture that continues the last step
  /// (wheel turns in a row) rather than making a new one.
  replace(snapshot) {
    this.past[this.past.length - 1] = copy(snapshot);
    this.future = [];
  }

  /// The newest state (a copy).
  get current() { return copy(this.past[this.past.length - 1]); }

  /// The state before the newest one (a copy), or null when there is none.
  get previous() { return this.canUndo ? copy(this.past[this.past.length - 2]) : null; }

  get canUndo() { return this.past.length > 1; }
  get canRedo() { return this.future.length > 0; }

  /// Returns the previous state (a copy), or null when there is none.
  undo() {
    if (!this.canUndo) return null;
    this.future.push(this.past.pop());
    return copy(this.past[this.past.length - 1]);
  }

  /// Forgets the newest state without keeping it for redo (a step the server
  /// refused); returns the state before it (a copy), or null when there is none.
  drop() {
    if (!this.canUndo) return null;
    this.past.pop();
    return copy(this.past[this.past.length - 1]);
  }

  /// Returns the next state (a copy), or null when there is none.
  redo() {
    if (!this.canRedo) return null;
    const next = this.future.pop();
    this.past.push(next);
    return copy(next);
  }
}
