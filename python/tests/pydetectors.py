"""Python detectors for `evaluate()` tests (importable, so a process pool can pickle them)."""

LOOP_DRIFT = 6.0
LOOP_H = 60.0


class Cusum:
    """The built-in `cusum` detector, every rule of it (examples/detectors/cusum.py, as a
    class): Page's CUSUM on the filter's NIS (drift 6, h from `threshold` or 30), the
    wheel-loop CUSUM beside it (drift 6, h 60), warm-up, held steps, latching."""

    drift = 6.0

    def reset(self, hello):
        self.h = hello.get("threshold") or 30.0
        self.warmup = hello.get("warmup_steps", 20)
        self.steps = 0
        self.g = 0.0
        self.score = 0.0
        self.loop_g = 0.0
        self.alarm = False

    def rearm(self, msg):
        self.warmup = msg["warmup_steps"]
        self.steps = 0
        self.g = 0.0
        self.score = 0.0
        self.loop_g = 0.0
        self.alarm = False

    def step(self, msg):
        self.steps += 1
        warmup = self.steps <= self.warmup
        nis = msg["filter"]["nis"]
        held = msg["measurement"] is None or nis is None
        if not held:
            if not warmup:
                self.g = max(self.g + nis - self.drift, 0.0)
            self.score = 0.0 if warmup else self.g
        loop = msg.get("loop_nis")
        if loop is not None and not warmup:
            self.loop_g = max(self.loop_g + loop - LOOP_DRIFT, 0.0)
        camera = not held and self.score > self.h
        by_loop = not camera and self.loop_g > LOOP_H
        if not warmup and not self.alarm and (camera or by_loop):
            self.alarm = True
        return {"score": self.score, "alarm": self.alarm}


class Never:
    """Never alarms; its score is the step number."""

    def reset(self, hello):
        pass

    def step(self, msg):
        return {"score": float(msg["step"]), "alarm": False}


class Broken:
    """Raises at step 5."""

    def reset(self, hello):
        pass

    def step(self, msg):
        if msg["step"] == 5:
            raise ZeroDivisionError("broken on purpose")
        return {"score": 0.0, "alarm": False}


class FrameProbe:
    """Asks for frames as numpy arrays; its score is the frame's mean brightness, and it
    checks each frame against the hello's camera size."""

    frames = "array"

    def reset(self, hello):
        assert hello["frames"] == self.frames
        self.size = (hello["camera"]["height"], hello["camera"]["width"], 3)

    def image(self, frame):
        return frame

    def step(self, msg):
        f = msg.get("frame")
        if f is None:
            return {"score": -1.0, "alarm": False}
        a = self.image(f)
        assert a.shape == self.size and a.dtype.name == "uint8", (a.shape, a.dtype)
        return {"score": float(a.mean()), "alarm": False}


class RawFrameProbe(FrameProbe):
    """The external protocol's raw frame: base64 RGB8, decoded here to the same array."""

    frames = "raw"

    def image(self, frame):
        import base64

        import numpy as np

        assert frame["encoding"] == "raw"
        data = np.frombuffer(base64.b64decode(frame["data"]), dtype=np.uint8)
        return data.reshape(frame["height"], frame["width"], 3)


class BadFrames(Never):
    frames = "jpeg"
