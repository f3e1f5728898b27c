import { describe, expect, it } from "vitest";
import { FrameError, parseFrame } from "./frames";

describe("parseFrame", () => {
  it("returns each frame type the server sends", () => {
    expect(parseFrame('{"type":"snapshot","part":1,"parts":1,"drones":{}}').type).toBe("snapshot");
    expect(parseFrame('{"type":"telemetry","drones":{"d1":{}}}').type).toBe("telemetry");
    expect(parseFrame('{"type":"events","events":[]}').type).toBe("events");
    expect(parseFrame('{"type":"dropped","count":3,"total":9}').type).toBe("dropped");
    expect(parseFrame('{"type":"live","ok":false}').type).toBe("live");
  });

  it.each([
    ["not json", "not JSON"],
    ["[1]", "not a JSON object"],
    ['{"type":"surprise"}', 'unknown frame type "surprise"'],
    ['{"type":"telemetry"}', "telemetry frame without a drones object"],
    ['{"type":"snapshot","drones":{}}', "snapshot frame with part undefined of undefined"],
    ['{"type":"snapshot","part":3,"parts":2,"drones":{}}', "snapshot frame with part 3 of 2"],
    ['{"type":"snapshot","part":0,"parts":2,"drones":{}}', "snapshot frame with part 0 of 2"],
    ['{"type":"events","events":{}}', "events frame without an events list"],
    ['{"type":"live"}', "live frame without ok"],
  ])("refuses %s naming what is wrong", (text, message) => {
    expect(() => parseFrame(text)).toThrow(FrameError);
    expect(() => parseFrame(text)).toThrow(message);
  });
});
