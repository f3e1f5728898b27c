import { describe, expect, it } from "vitest";
import { FrameError, type SnapshotFrame } from "./frames";
import { SnapshotAssembler } from "./snapshot";

function part(index: number, parts: number, ...ids: string[]): SnapshotFrame {
  const drones = Object.fromEntries(ids.map((id) => [id, { record: null, telemetry: null }]));
  return { type: "snapshot", part: index, parts, drones };
}

describe("SnapshotAssembler", () => {
  it("gives the whole fleet once the last part is in, and nothing before", () => {
    const assembler = new SnapshotAssembler();
    expect(assembler.add(part(1, 3, "d1", "d2"))).toBeNull();
    expect(assembler.assembling).toBe(true);
    expect(assembler.add(part(2, 3, "d3"))).toBeNull();
    const whole = assembler.add(part(3, 3, "d4"));
    expect(Object.keys(whole!.drones)).toEqual(["d1", "d2", "d3", "d4"]);
    expect(assembler.assembling).toBe(false);
  });

  it("takes a snapshot of one part at once", () => {
    expect(Object.keys(new SnapshotAssembler().add(part(1, 1, "d1"))!.drones)).toEqual(["d1"]);
  });

  it("refuses a part out of order by name and starts over with the next first part", () => {
    const assembler = new SnapshotAssembler();
    assembler.add(part(1, 3, "d1"));
    expect(() => assembler.add(part(3, 3, "d3"))).toThrow(FrameError);
    expect(assembler.assembling).toBe(false);
    expect(() => assembler.add(part(2, 3, "d2"))).toThrow("snapshot part 2 of 3 where a first part was due");
    assembler.add(part(1, 2, "d5"));
    expect(Object.keys(assembler.add(part(2, 2, "d6"))!.drones)).toEqual(["d5", "d6"]);
  });

  it("gives up an unfinished snapshot when a new one starts (a reconnection)", () => {
    const assembler = new SnapshotAssembler();
    assembler.add(part(1, 2, "old"));
    expect(assembler.add(part(1, 2, "new1"))).toBeNull();
    expect(Object.keys(assembler.add(part(2, 2, "new2"))!.drones)).toEqual(["new1", "new2"]);
  });
});
