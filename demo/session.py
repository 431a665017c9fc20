"""One scene, one robot, many commands: the perceive -> understand -> grasp -> hand over loop.

``DemoSession`` owns the simulation, the Panda, the camera and the scene (all
built from one seed) and serves commands one after another: it renders the
top-down frame, asks a ``Detector`` for ranked grasps on the commanded object,
executes the best one through the robot side and writes one ``TrialRecord``.
The handed-over object leaves the table, so the next command sees the rest.

Detectors: ``demo.detectors.CGNetDetector`` (the network on the shipped
weights) and ``demo.detectors.OracleDetector`` (the best visible ground-truth
grasp on the target: the robot side's upper bound).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from demo.detectors import Detection
from demo.record import TrialRecord
from objects.grasps import Grasp, is_correct
from objects.ground_truth import visible_grasps
from objects.scene import Scene, SceneConfig, build_scene
from robots.camera import Camera, CameraConfig, Frame
from robots.grasp_pose import MIN_GRIP, GraspPose, grasp_poses, rectangle_mask
from robots.grasping import (
    ExecutionResult,
    HandoverPose,
    PickConfig,
    ReceiverZone,
    pick_and_handover,
)
from robots.nudge import Nudge, nudge_to_clear
from robots.panda import Panda
from robots.sim import Sim
from robots.sim_adapters import SimSense, sim_motion
from robots.video import VideoRecorder

Report = Callable[[str], None]

RETRIEVAL_IOU = 0.5  # a retrieval box is on an object at this overlap (detection's rule)
NUDGE_TOP = 3  # ranked grasps nudged when none comes down clear (0: none; docs/results.md)
# A clear grasp scored within BALANCE_SCORE of the first clear one is as good to the
# network; it runs instead when it lies BALANCE_GAIN [m] nearer the middle of all the
# ranked grasps (the object's middle: the network spreads its grasps over the object's
# graspable parts), so that a long object is not lifted by its end (docs/demo.md).
BALANCE_SCORE = 0.01
BALANCE_GAIN = 0.04  # [m]


class Detector(Protocol):
    """Ranked image grasps on the object a command asks for (empty = not there), with
    what each of the detector's stages did (``demo.detectors.Detection``): ``serve``
    tells the stages' notes and keeps their record fields."""

    name: str

    def detect(self, frame: Frame, text: str, session: DemoSession) -> Detection: ...


@dataclass(frozen=True)
class Heard:
    """What the speech stage produced for a spoken command (None fields for typed text)."""

    transcript: str | None = None
    exact: bool | None = None  # transcript == command after normalisation
    engine: str | None = None
    seconds: float | None = None
    relisten: dict[str, Any] | None = None  # demo.hearing.Relistened.to_dict(), if asked
    look_alike: dict[str, Any] | None = None  # demo.hearing.look_alike's, if one was taken
    renamed: dict[str, Any] | None = None  # demo.hearing.Renamed.to_dict(), if one was taken


MAX_LAYOUTS = 100  # layouts tried per scene (a visible target refuses some: an apple
# partly covered by a phone took 57 in the seed-10 multi batch; a scene found sooner is unchanged)


class DemoSession:
    """A scene with the Panda, served command by command.

    Use as a context manager (the simulation is always closed)::

        with DemoSession(SceneConfig("clutter", target="pliers"), seed=3) as s:
            record = s.serve("pass me the pliers", detector)

    ``visible_target``: resample a layout where the config's target shows no
    visible ground-truth grasp (hidden under another object), so that a trial
    asks for something that can be seen and grasped. ``nudge_top``: how many of the
    ranked grasps ``choose_grasp`` may nudge when none comes down clear (0: never).
    """

    def __init__(self, config: SceneConfig, seed: int, gui: bool = False,
                 camera: CameraConfig | None = None, handover: HandoverPose | None = None,
                 receiver: ReceiverZone | None = None, pick: PickConfig | None = None,
                 report: Report | None = print, visible_target: bool = True,
                 nudge_top: int = NUDGE_TOP) -> None:
        self.config = config
        self.nudge_top = nudge_top
        self.seed = seed
        self.gui = gui
        self.handover = handover or HandoverPose()
        self.receiver = receiver = receiver or ReceiverZone()
        self.pick = pick or PickConfig()
        self.say: Report = report or (lambda _line: None)
        self.camera = Camera(camera)
        t0 = time.perf_counter()
        self.sim = Sim(gui=gui)
        try:
            self.panda = Panda(self.sim)
            receiver.spawn(self.sim)
            self.scene: Scene = build_scene(
                self.sim, np.random.default_rng(seed), config, max_attempts=MAX_LAYOUTS,
                accept=self._target_graspable if visible_target else None)
            for obj in self.scene.objects:  # settled: asleep until the hand reaches them
                self.sim.allow_sleep(obj.name, now=True)
        except BaseException:
            self.sim.close()
            raise
        self.scene_seconds = round(time.perf_counter() - t0, 4)
        self.handed: list[str] = []  # body names handed over so far
        self.say(f"scene: {config.kind} ({config.arrangement}), "
                 f"{', '.join(o.label for o in self.scene.objects)}; seed {seed}"
                 f"{', unseen instances' if config.split == 'unseen' else ''}"
                 f" ({self.scene_seconds:.2f} s)")

    def _target_graspable(self, scene: Scene) -> str | None:
        """A layout check: the target (when the config names one) keeps at least one visible
        ground-truth grasp, so "partly covered" stays partly graspable, as the paper's
        hand-arranged scenes are."""
        target = scene.target
        if target is None:
            return None
        frame = self.camera.capture(self.sim)
        if not visible_grasps(self.sim, self.camera, frame, scene).get(target.name):
            return f"the {target.category} shows no graspable part"
        return None

    def __enter__(self) -> DemoSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.sim.close()

    # ------------------------------------------------------------ scene state
    @property
    def on_table(self) -> list[str]:
        """Categories still on the table."""
        return [o.category for o in self.scene.objects if o.name not in self.handed]

    def capture(self) -> Frame:
        return self.camera.capture(self.sim)

    def ground_truth(self, frame: Frame) -> dict[str, list[Grasp]]:
        """Visible GT grasps of the objects still on the table (body name -> grasps)."""
        gts = visible_grasps(self.sim, self.camera, frame, self.scene)
        return {k: v for k, v in gts.items() if k not in self.handed}

    def body_under(self, frame: Frame, grasp: Grasp) -> str | None:
        """The scene object whose pixels lie under the grasp centre, else the one with the
        most pixels between the jaws (the grasp rectangle; a grasp across both grips of a
        pair of pliers has the table under its centre); None: no object there."""
        names = {o.name for o in self.scene.objects}
        u = int(np.clip(grasp.x, 0, frame.seg.shape[1] - 1))
        v = int(np.clip(grasp.y, 0, frame.seg.shape[0] - 1))
        name = self.sim.name_of(int(frame.seg[v, u]))
        if name in names:
            return name
        ids = frame.seg[rectangle_mask(frame.seg.shape, grasp)]
        counts = {n: int((ids == self.sim.body_id(n)).sum()) for n in names}
        best = max(counts, key=counts.get, default=None)
        return best if best is not None and counts[best] > 0 else None

    def judge_grasp(self, frame: Frame, grasp: Grasp,
                    target_body: str | None) -> tuple[str | None, bool, bool]:
        """(the body under ``grasp``, whether it is on ``target_body``, whether it matches
        one of the target's ground-truth grasps): the grasp-detection stage of a record."""
        body = self.body_under(frame, grasp)
        if target_body is None:
            return body, False, False
        gts = self.ground_truth(frame).get(target_body, [])
        correct = is_correct(grasp.as_array(), [g.as_array() for g in gts])
        if correct and body != target_body:
            # the rectangle matches one of the target's grasps, though another object
            # lies under its centre (across the open handles of pliers on a wallet)
            body = target_body
        return body, body == target_body, correct

    def judge_retrieval(self, frame: Frame, box: list[float] | None,
                        target_body: str | None) -> dict[str, Any]:
        """The cascade's object-retrieval stage of a record (``demo.detectors``'
        ``retrieval_box``, x0 y0 x1 y1 px, or None), judged as a detection: ``retrieved``
        the category of the object whose visible box (its segmentation's bounds) overlaps
        it most, ``retrieval_iou`` that overlap, and ``retrieval_correct``: that object is
        the target at IoU >= ``RETRIEVAL_IOU``, or no box for an absent one."""
        if box is None:
            return {"retrieved": None, "retrieval_iou": None,
                    "retrieval_correct": target_body is None}
        import torch

        from cgnet.model.box_ops import box_iou

        names, seen = [], []
        for o in self.scene.objects:
            if o.name in self.handed:
                continue
            ys, xs = np.nonzero(frame.seg == self.sim.body_id(o.name))
            if xs.size:
                names.append(o.name)
                seen.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        best, best_iou = None, 0.0
        if names:
            ious = box_iou(torch.tensor([box], dtype=torch.float32),
                           torch.tensor(seen, dtype=torch.float32))[0]
            k = int(ious.argmax())
            if float(ious[k]) > 0:
                best, best_iou = names[k], float(ious[k])
        return {"retrieved": self.category_of(best), "retrieval_iou": round(best_iou, 3),
                "retrieval_correct": best is not None and best == target_body
                and best_iou >= RETRIEVAL_IOU}

    def target_body(self, target: str | None) -> str | None:
        """The body of category ``target`` still on the table (None: absent or None)."""
        if target is None:
            return None
        for o in self.scene.objects:
            if o.category == target and o.name not in self.handed:
                return o.name
        return None

    # ------------------------------------------------------------ one command
    def serve(self, command: str, detector: Detector, target: str | None = "auto",
              heard: Heard | None = None, video: Path | None = None) -> TrialRecord:
        """Detect, execute and hand over for one command; the record says what happened.

        ``target`` is the category the command asks for when it is on the
        table (None = the commanded object is absent); "auto" reads it from
        the scene config. ``video``: an MP4 of the execution is written there
        (side view, ``robots.video``; nothing when the robot does not move).
        Robot and detector errors become an ``error`` record; they never escape.
        """
        heard = heard or Heard()
        target = self.config.target if target == "auto" else target
        base = dict(command=command, transcript=heard.transcript, target=target, seed=self.seed,
                    tool=detector.name, scene=self.config.kind,
                    arrangement=self.config.arrangement, unseen=self.config.split == "unseen",
                    meshes=tuple(o.mesh for o in self.scene.objects
                                 if o.mesh and o.name not in self.handed))
        timings: dict[str, float] = {"scene": self.scene_seconds}
        if heard.seconds is not None:
            timings["voice"] = round(heard.seconds, 4)
        stages: dict[str, bool | None] = {"voice": heard.exact}
        objects = tuple(self.on_table)
        text = heard.transcript if heard.transcript is not None else command
        try:
            t0 = time.perf_counter()
            frame = self.capture()
            detection = detector.detect(frame, text, self)
            grasps = detection.grasps
            timings["grasp_detection"] = round(time.perf_counter() - t0, 4)
            target_body = self.target_body(target)
            record = dict(base, objects=objects, grasps=tuple(g.to_dict() for g in grasps),
                          timings=timings)
            notes: dict[str, Any] = dict(detection.fields)
            if "retrieval_box" in notes:  # the cascade's first stage, judged like a grasp
                notes.update(self.judge_retrieval(frame, notes["retrieval_box"], target_body))
            for second in ("relisten", "look_alike", "renamed"):  # demo.hearing's
                if getattr(heard, second) is not None:
                    notes[second] = getattr(heard, second)
            for line in detection.notes:
                self.say(line)
            if not grasps:
                stages["grasp_detection"] = target_body is None
                self.say(f"grasp detection: no grasp for {text!r}: the object was not found"
                         f" ({timings['grasp_detection']:.2f} s); the robot does not move")
                return TrialRecord(**record, stages=stages, outcome="not_found",
                                   sim_time=round(self.sim.time, 4),
                                   extra={"grasp_correct": target_body is None, **notes})
            t0 = time.perf_counter()
            choice = self.choose(grasps, frame)
            timings["grasp_choice"] = round(time.perf_counter() - t0, 4)
            chosen, pose, best = choice.index, choice.pose, grasps[choice.index]
            body, on_target, correct = self.judge_grasp(frame, best, target_body)
            stages["grasp_detection"] = on_target
            self.say(f"grasp detection: {len(grasps)} grasp(s) ({timings['grasp_detection']:.2f}"
                     f" s); executing #{chosen}: x={best.x:.1f} y={best.y:.1f} "
                     f"theta={best.theta:.1f} w={best.w:.1f} h={best.h:.1f}"
                     f" score={best.score if best.score is not None else float('nan'):.2f}"
                     f" on {self.category_of(body) or 'nothing'}")
            if choice.passed_over is not None:
                self.say(f"#{chosen} runs instead of #{choice.passed_over}, scored as well and"
                         f" nearer the middle of the ranked grasps (not lifted by an end)")
            if choice.nudge is not None:
                n, e = choice.nudge, choice.executed
                self.say(f"no ranked grasp comes down clear; nudged #{chosen} by shift "
                         f"{n.shift * 1000:+.0f} mm, slide {n.slide * 1000:+.0f} mm, turn "
                         f"{n.turn:+.0f} deg, widen {n.widen * 1000:+.0f} mm: x={e.x:.1f} "
                         f"y={e.y:.1f} theta={e.theta:.1f} w={e.w:.1f}")
            if body is None:  # nothing under the grasp: the fingers would close on air
                body = target_body
            if video is None:
                result, held = self._execute(pose, body)
            else:
                with VideoRecorder(self.sim, video) as recorder:
                    result, held = self._execute(pose, body)
                self.say(f"video: {video} ({recorder.frames} frames)")
            if held != body:
                self.say(f"the fingers came up with the {self.category_of(held)}")
                body = held
            timings.update(robot_timings(result))
            say_result(self.say, result)
            if result.handover and body is not None:
                self._remove(body)
            return TrialRecord(
                **record, stages=dict(stages, execution=result.execution,
                                      handover=result.handover),
                outcome=result.outcome, chosen_grasp=chosen,
                gripper_pose=pose_record(choice, result.yaw),
                robot_stages=dict(result.stages), detail=result.detail,
                sim_time=round(self.sim.time, 4),
                extra={"grasp_correct": correct, "grasped_object": self.category_of(body),
                       **notes})
        except Exception as e:  # noqa: BLE001 - a trial never takes a batch down
            self.say(f"error: {type(e).__name__}: {e}")
            return TrialRecord(**base, objects=objects, grasps=(), stages=stages,
                               outcome="error", error=f"{type(e).__name__}: {e}",
                               timings=timings)

    def category_of(self, body: str | None) -> str | None:
        """The category of the scene body ``body`` (None for None)."""
        return None if body is None else self.scene.by_name(body).category

    def choose(self, grasps: Sequence[Grasp], frame: Frame) -> Choice:
        """The grasp the robot runs of the ranked ``grasps`` (``choose_grasp``)."""
        return choose_grasp(grasps, frame.depth, self.camera, self.nudge_top)

    def _execute(self, pose: GraspPose, body: str | None
                 ) -> tuple[ExecutionResult, str | None]:
        """Pick and hand over ``body`` (None: nothing under the grasp); the result and the
        object the fingers held (another one when they came up with it: ``SimSense``)."""
        motion = sim_motion(self.sim, self.panda, self.pick.speed_scale, realtime=self.gui)
        sense_body = body if body is not None else self.scene.objects[0].name
        others = [o.name for o in self.scene.objects if o.name not in self.handed]
        sense = SimSense(self.sim, self.panda, sense_body, self.receiver, others)
        result = pick_and_handover(pose, motion, sense.sense(), self.handover, self.pick)
        return result, (sense.held if sense.held != sense_body else body)

    def _remove(self, body: str) -> None:
        """The person took the object: it leaves the simulation."""
        self.sim.remove(body)
        self.handed.append(body)


@dataclass(frozen=True)
class Choice:
    """The grasp the robot executes: ``index`` into the ranked grasps, its gripper
    ``pose``, and the ``nudge`` that made its fingers come down clear (None: the ranked
    grasp as the network gave it) with the ``executed`` image rectangle; ``passed_over``:
    the first clear grasp, when a ``balanced`` one nearer the grasps' middle runs instead."""

    index: int
    pose: GraspPose
    executed: Grasp
    nudge: Nudge | None = None
    passed_over: int | None = None


def choose_grasp(grasps: Sequence[Grasp], depth: np.ndarray, camera: Camera,
                 nudge_top: int = NUDGE_TOP) -> Choice:
    """The grasp to execute: the first (best-ranked) whose fingers come down clear
    (``GraspPose.clear``), or the ``balanced`` one of the clear grasps scored as well
    as it; when none does and the first's fingertips would stop less
    than ``MIN_GRIP`` below its top (on a cover, or the object's own rim), the smallest
    nudge that clears one of the first ``nudge_top`` grasps
    (``robots.nudge.nudge_to_clear``, tried in rank order); when no nudge clears
    any, the smallest nudge that still reaches ``MIN_GRIP`` below the top, of the
    best-ranked grasp that has one (the hand pressing on a low neighbour, say); else
    the first as it is (a grasp stopped by the support under the target still holds it
    when its fingertips reach ``MIN_GRIP`` below the top; nudged, they could close on
    the support). A grasp centred outside the depth image raises ``RobotError``
    (``robots.grasp_pose.grasp_poses``)."""
    if not grasps:
        raise ValueError("no grasp to choose from")
    poses = grasp_poses(grasps, depth, camera)
    clear = [i for i, pose in enumerate(poses) if pose.clear]
    if clear:
        i = balanced(grasps, poses, clear)
        return Choice(i, poses[i], grasps[i], passed_over=clear[0] if i != clear[0] else None)
    first = poses[0]
    if first.grip >= MIN_GRIP:  # stopped on the support, yet low enough to hold it
        return Choice(0, first, grasps[0])
    holding: Choice | None = None
    for i, g in enumerate(grasps[:nudge_top]):
        found = nudge_to_clear(g, depth, camera, min_grip=MIN_GRIP)
        if found is not None:
            nudge, rect, pose = found
            choice = Choice(i, pose, Grasp(rect.x, rect.y, rect.theta, rect.w, rect.h,
                                           g.score), nudge)
            if pose.clear:
                return choice
            holding = holding or choice
    return holding or Choice(0, first, grasps[0])


def balanced(grasps: Sequence[Grasp], poses: Sequence[GraspPose], clear: Sequence[int],
             score_margin: float = BALANCE_SCORE, gain: float = BALANCE_GAIN) -> int:
    """Of the ``clear`` grasps (indices into ``grasps`` and their ``poses``, best first),
    the first, or the one nearest the middle of all the grasps' positions among those
    scored within ``score_margin`` of the first, when it is more than ``gain`` [m]
    nearer that middle than the first is: a wrench lifted across its head's back swings
    out of the pads more often than one lifted by its grip (docs/results.md "Session
    28"). Grasps without scores: the first."""
    best = clear[0]
    if any(g.score is None for g in grasps):
        return best
    xy = np.array([p.position[:2] for p in poses])
    off = np.linalg.norm(xy - xy.mean(axis=0), axis=1)
    near = [i for i in clear if grasps[i].score >= grasps[best].score - score_margin]
    nearest = min(near, key=lambda i: off[i])
    return nearest if off[best] - off[nearest] > gain else best


def pose_record(choice: Choice, yaw: float | None = None) -> dict[str, Any]:
    """The trial record's ``gripper_pose`` of ``choice``: the TCP position, ``yaw`` as
    executed (None: the pose's), opening, top, clear, and the nudge with the executed
    rectangle (None when the ranked grasp ran as it was)."""
    pose = choice.pose
    return {"position": [round(v, 5) for v in pose.position],
            "yaw": round(yaw if yaw is not None else pose.yaw, 5),
            "opening": round(pose.opening, 5), "top": round(pose.top, 5),
            "clear": pose.clear,
            "nudge": None if choice.nudge is None else {
                k: round(v, 4) for k, v in asdict(choice.nudge).items()},
            "executed": None if choice.nudge is None else {
                k: round(float(v), 3) for k, v in asdict(choice.executed).items()
                if k != "score"}}


def robot_timings(result: ExecutionResult) -> dict[str, float]:
    """Wall seconds of the record's execution (to the 3 s hold) and handover stages."""
    w = result.wall_time
    execution = sum(w.get(k, 0.0) for k in ("pick", "lift", "hold"))
    handover = sum(w.get(k, 0.0) for k in ("transfer", "release"))
    out = {"execution": round(execution, 4)}
    if handover:
        out["handover"] = round(handover, 4)
    return out


def say_result(say: Report, result: ExecutionResult) -> None:
    s = result.stages
    say(f"execution: grasped={s['grasped']} lifted={s['lifted']} held 3 s={s['held']}"
        f" -> {result.execution}")
    say(f"handover: at pose={s['at_handover']} released into receiver={s['released']}"
        f" -> {result.handover}")
    say(f"outcome: {result.outcome}" + (f" ({result.detail})" if result.detail else "")
        + f"; simulated {sum(result.sim_time.values()):.1f} s in "
        f"{sum(result.wall_time.values()):.2f} s")
