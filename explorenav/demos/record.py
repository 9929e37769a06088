"""Record a human demonstration from the keyboard, in a terminal.

The terminal shows what the policy sees: the RGB frame, the fine (4 m) and
coarse (40 m) egocentric maps (agent at the centre, heading up, marked red),
drawn with upper-half-block characters (two pixels per character row,
foreground = upper pixel, background = lower pixel; needs a true-colour
terminal about 130 columns wide).

Keys:
    w  forward          s  backward
    a  strafe left      d  strafe right
    q  turn left (9°)   e  turn right (9°)
    arrow keys: up/down forward/backward, left/right turns
    u  undo the last step (the episode is re-simulated from its start without it)
    x  save and quit (needs at least 100 steps, the paper's minimum)
    Esc or Q  quit without saving

The demo is appended to the output file (created if missing; an existing
file must be a valid demo file), written atomically, with source "human".

`Recorder` holds the session and takes key names (`handle_key`), so tests
and other front ends can drive it headless; `run_terminal` is the thin
termios loop around it.
"""

from __future__ import annotations

import os
import select
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from rich.console import Console, ConsoleOptions, Group, RenderResult
from rich.segment import Segment
from rich.style import Style
from rich.table import Table
from rich.text import Text

from explorenav.demos.schema import MIN_DEMO_STEPS, make_demo, read_demos, write_demos
from explorenav.errors import ExploreNavError
from explorenav.sim.actions import ACTION_NAMES, Action

KEY_ACTIONS = {
    "w": Action.FORWARD,
    "s": Action.BACKWARD,
    "a": Action.STRAFE_LEFT,
    "d": Action.STRAFE_RIGHT,
    "q": Action.TURN_LEFT,
    "e": Action.TURN_RIGHT,
    "up": Action.FORWARD,
    "down": Action.BACKWARD,
    "left": Action.TURN_LEFT,
    "right": Action.TURN_RIGHT,
}
QUIT_KEYS = ("esc", "Q")
HELP = "w/s forward/back · a/d strafe · q/e turn · u undo · x save & quit · Esc/Q quit"


class HalfBlockImage:
    """A rich renderable drawing an (H, W, 3) uint8 image with '▀': two pixel rows per text row."""

    def __init__(self, image: np.ndarray):
        img = np.asarray(image, dtype=np.uint8)
        if img.shape[0] % 2:
            img = np.concatenate([img, np.zeros_like(img[:1])])
        self.image = img

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        img = self.image
        styles: dict[tuple, Style] = {}
        for r in range(0, img.shape[0], 2):
            top, bottom = img[r], img[r + 1]
            for c in range(img.shape[1]):
                key = (*top[c].tolist(), *bottom[c].tolist())
                style = styles.get(key)
                if style is None:
                    style = styles[key] = Style(color=f"rgb({key[0]},{key[1]},{key[2]})", bgcolor=f"rgb({key[3]},{key[4]},{key[5]})")
                yield Segment("▀", style)
            yield Segment.line()

    def __rich_measure__(self, console, options):
        from rich.measure import Measurement

        return Measurement(self.image.shape[1], self.image.shape[1])


def _marked(crop: np.ndarray) -> np.ndarray:
    """An egocentric map crop with the agent (the centre) marked red."""
    out = crop.copy()
    c = out.shape[0] // 2
    out[c - 1 : c + 1, c - 1 : c + 1] = (255, 0, 0)
    return out


class Recorder:
    """A keyboard recording session in one house. Drive it with `handle_key`; draw it with `view`."""

    def __init__(self, house_path: str | Path, out_file: str | Path, seed: int = 0, start_pose: tuple[float, float, float] | None = None, pixels: int = 40):
        from explorenav.env.explore_env import ExploreNavEnv
        from explorenav.houses.schema import load_house
        from explorenav.io import file_sha256

        self.house_path = Path(house_path)
        self.out_file = Path(out_file)
        self.house = load_house(self.house_path)  # a clear error for a bad house file
        self.house_sha256 = file_sha256(self.house_path)
        if self.out_file.is_dir():
            raise ExploreNavError(f"{self.out_file}: is a directory, expected a demo file path")
        if self.out_file.exists() and self.out_file.stat().st_size > 0:
            read_demos(self.out_file)  # fail now, not after the person's work, if it is not a demo file
        self.seed = seed
        self.pixels = pixels
        self.env = ExploreNavEnv(houses=(str(self.house_path),), noise_eta=0.0, max_steps=10**9)
        options: dict = {"house": str(self.house_path)}
        if start_pose is not None:
            options["start_pose"] = tuple(float(v) for v in start_pose)
        try:
            self.obs, self.info = self.env.reset(seed=seed, options=options)
        except ExploreNavError as err:
            raise ExploreNavError(f"{self.house_path}: {err}") from None
        self.start_pose = tuple(self.info["pose"])
        self.actions: list[str] = []
        self.poses: list[tuple[float, float, float]] = [self.start_pose]
        self.undos = 0
        self.started = time.time()
        self.saved = False
        self.done = False
        self.message = "ready"

    # -- the session ---------------------------------------------------------------------------
    def _step(self, action: Action) -> None:
        self.obs, _, _, _, self.info = self.env.step(int(action))
        self.actions.append(ACTION_NAMES[action])
        self.poses.append(tuple(self.info["pose"]))

    def undo(self) -> None:
        if not self.actions:
            self.message = "nothing to undo"
            return
        keep = self.actions[:-1]
        self.obs, self.info = self.env.reset(seed=self.seed, options={"house": str(self.house_path), "start_pose": self.start_pose})
        self.actions, self.poses = [], [self.start_pose]
        for name in keep:
            self._step(Action[name.upper()])
        self.undos += 1
        self.message = f"undone (step {len(self.actions)})"

    def save(self) -> bool:
        """Append the demo to the output file; False (with a message) if it cannot be saved yet."""
        if len(self.actions) < MIN_DEMO_STEPS:
            self.message = f"only {len(self.actions)} steps: a demo needs at least {MIN_DEMO_STEPS} (Esc/Q quits without saving)"
            return False
        meta = {
            "recorder": "explorenav.demos.record",
            "seed": self.seed,
            "door_mode": self.env.config.door_mode,
            "undos": self.undos,
            "seconds": round(time.time() - self.started, 1),
        }
        demo = make_demo(self.house.id, self.house_sha256, self.poses, self.actions, "human", meta)
        try:
            existing = read_demos(self.out_file) if self.out_file.exists() and self.out_file.stat().st_size > 0 else []
            write_demos(self.out_file, existing + [demo])
        except (ExploreNavError, OSError) as err:
            self.message = f"not saved: {err}"
            return False
        self.saved = True
        n = len(existing) + 1
        self.message = f"saved {len(self.actions)} steps to {self.out_file} ({n} demo{'s' if n > 1 else ''} in the file)"
        return True

    def handle_key(self, key: str) -> bool:
        """Apply one key (a character, or 'esc', 'up', 'down', 'left', 'right'); False once the session is over."""
        if self.done:
            return False
        if key in KEY_ACTIONS:
            action = KEY_ACTIONS[key]
            self._step(action)
            self.message = f"{ACTION_NAMES[action]}" + (" (bump)" if self.obs["bump"][0] else "")
        elif key == "u":
            self.undo()
        elif key == "x":
            if self.save():
                self.done = True
        elif key in QUIT_KEYS:
            self.message = "quit without saving"
            self.done = True
        else:
            self.message = f"unknown key {key!r} ({HELP})"
        return not self.done

    def close(self) -> None:
        self.env.close()

    # -- drawing -------------------------------------------------------------------------------
    def _panel(self, image: np.ndarray, nearest: bool) -> HalfBlockImage:
        p = self.pixels
        interp = cv2.INTER_NEAREST if nearest else cv2.INTER_AREA
        return HalfBlockImage(cv2.resize(image, (p, p), interpolation=interp))

    def view(self) -> Group:
        grid = Table.grid(padding=(0, 2))
        for _ in range(3):
            grid.add_column()
        grid.add_row(Text("camera"), Text("fine map (4 m)"), Text("coarse map (40 m)"))
        grid.add_row(
            self._panel(self.obs["rgb"], nearest=False),
            self._panel(_marked(self.obs["fine_map"]), nearest=True),
            self._panel(_marked(self.obs["coarse_map"]), nearest=False),
        )
        x, y, yaw = self.info["pose"]
        status = Text(
            f"{self.house.id}  step {len(self.actions)}  pose ({x:.2f}, {y:.2f}, {np.degrees(yaw):.0f}°)  "
            f"covered {self.info['true_coverage_m2']:.1f} m²  bumps {self.info['collisions']}"
        )
        return Group(grid, status, Text(self.message, style="bold"), Text(HELP, style="dim"))


# -- the terminal loop ---------------------------------------------------------------------------
_ESCAPES = {"[A": "up", "[B": "down", "[C": "right", "[D": "left", "OA": "up", "OB": "down", "OC": "right", "OD": "left"}


def read_key(fd: int) -> str:
    """One key from a terminal in cbreak mode: a character, 'esc', or an arrow key name."""
    ch = os.read(fd, 1).decode(errors="replace")
    if ch != "\x1b":
        return ch
    seq = ""
    while len(seq) < 2 and select.select([fd], [], [], 0.05)[0]:
        seq += os.read(fd, 1).decode(errors="replace")
    return _ESCAPES.get(seq, "esc" if not seq else f"esc{seq}")


def run_terminal(recorder: Recorder, console: Console | None = None) -> bool:
    """Run a recording session on the controlling terminal; returns True if a demo was saved."""
    import termios
    import tty

    from rich.live import Live

    if not sys.stdin.isatty():
        recorder.close()
        raise ExploreNavError("demos record needs an interactive terminal (stdin is not a TTY)")
    console = console or Console()
    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        with Live(recorder.view(), console=console, auto_refresh=False, screen=True) as live:
            while True:
                key = read_key(fd)
                if not recorder.handle_key(key):
                    break
                live.update(recorder.view(), refresh=True)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)
        recorder.close()
    console.print(recorder.message)
    return recorder.saved


def record_demo(house_path: str | Path, out_file: str | Path, seed: int = 0, console: Console | None = None) -> dict:
    """The `demos record` command: an interactive session; returns {"saved", "steps", "out", "message"}."""
    recorder = Recorder(house_path, out_file, seed)
    saved = run_terminal(recorder, console)
    return {"saved": saved, "steps": len(recorder.actions), "out": str(out_file), "message": recorder.message}
