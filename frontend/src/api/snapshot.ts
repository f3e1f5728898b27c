/**
 * A snapshot of a large fleet comes in parts (a websocket message has a size limit on the server,
 * and a browser parses a smaller frame in a shorter task): the assembler puts them together, so
 * that the page replaces what it knew only once it has the whole fleet. The server sends the
 * parts one after the other; a part out of order (a lost or repeated one) is a FrameError and the
 * assembly starts over with the next first part.
 */
import { FrameError, type Snapshot, type SnapshotDrone, type SnapshotFrame } from "./frames";

export class SnapshotAssembler {
  private drones: Record<string, SnapshotDrone> = {};
  private parts = 0;
  private next = 1;

  /** Whether some parts of a snapshot arrived and others are still to come. */
  get assembling(): boolean {
    return this.next > 1;
  }

  /** Add a part: the whole snapshot once this was its last part, null while parts are missing. */
  add(frame: SnapshotFrame): Snapshot | null {
    if (frame.part === 1) {
      this.drones = {}; // a new snapshot: an unfinished one is given up
      this.parts = frame.parts;
    } else if (frame.part !== this.next || frame.parts !== this.parts) {
      const expected = this.next === 1 ? "a first part" : `part ${this.next} of ${this.parts}`;
      this.reset();
      throw new FrameError(`snapshot part ${frame.part} of ${frame.parts} where ${expected} was due`);
    }
    Object.assign(this.drones, frame.drones);
    if (frame.part < frame.parts) {
      this.next = frame.part + 1;
      return null;
    }
    const whole = { drones: this.drones };
    this.reset();
    return whole;
  }

  /** Forget the parts received (the socket closed). */
  reset(): void {
    this.drones = {};
    this.parts = 0;
    this.next = 1;
  }
}
