import { describe, expect, it } from "vitest";
import { ApiError, describeError, NetworkError } from "./errors";

describe("describeError", () => {
  it("puts a 409 in words, with the reason the ground gave", () => {
    const error = new ApiError(409, {
      code: "drone_timed_out",
      detail: "drone03 cannot take 'arm': it timed out (no message received recently)",
    });
    expect(describeError(error)).toBe(
      "Refused: the ground has lost contact with the drone. Drone03 cannot take 'arm': it timed out (no message received recently).",
    );
  });

  it("names each bad field of a 400", () => {
    const error = new ApiError(400, {
      code: "invalid_command",
      detail: "bad",
      errors: { alt: ["2000 is greater than the maximum of 1000"] },
    });
    expect(describeError(error)).toBe("Invalid command — alt: 2000 is greater than the maximum of 1000");
  });

  it("says how long to wait after a 429", () => {
    expect(describeError(new ApiError(429, { detail: "throttled" }, 2))).toBe("Too many commands: wait 2 s and try again.");
  });

  it("says the ground station did not answer when the request failed", () => {
    expect(describeError(new NetworkError(new TypeError("Failed to fetch")))).toBe(
      "The ground station did not answer (Failed to fetch)",
    );
  });
});
