"""The demo: a command (typed, a WAV file or the microphone) -> CGNet -> pick -> handover.

    python -m demo.run --text "pass me the pliers"
    python -m demo.run --voice command.wav --stt whisper --scene multi --seed 4
    python -m demo.run --mic --objects pliers,apple,tape,cup
    python -m demo.run                      # interactive: type, or press Enter to speak

Builds the scene from ``--seed`` (by default a cluttered one that holds the
object the command names; ``--objects`` / ``--target`` fix what is there),
renders the top-down frame, runs CGNet on the shipped weights, executes the
top-ranked grasp with the simulated Panda and hands the object over,
printing each stage. ``--out DIR`` writes the frame with the ranked grasps
drawn (the executed one highlighted) and the trial record, and with
``--video`` an MP4 of the execution from the side (and six of its frames
tiled in ``trial_video.png``); ``--json FILE`` writes the
record alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from cgnet.settings import add_inference_options, check_inference_options, inference_options
from cgnet.vocab import Vocabulary, tokenize
from demo import cli
from demo.detectors import CGNetDetector, CommandError, OracleDetector
from demo.hearing import hear
from demo.record import TrialRecord
from demo.session import NUDGE_TOP, DemoSession, Detector, Heard
from demo.speech.errors import SpeechError
from objects.grasps import Grasp, draw_grasps
from objects.meshes import MeshObject
from objects.model import ObjectError
from objects.scene import (
    ARRANGEMENTS,
    KINDS,
    MAX_OBJECTS,
    SceneConfig,
    choose_meshes,
    needs_target,
)

STT_ENGINES = ("auto", "vosk", "whisper", "sphinx")
DEFAULT_OBJECTS = 6  # in the default cluttered scene


class DemoError(ValueError):
    """A demo request that cannot run as given (an unknown object, a bad option mix)."""


def named_categories(text: str) -> list[str]:
    """Categories the command names (by their aliases), in order."""
    from cgnet.commands import mentions, registry_aliases

    return list(dict.fromkeys(mentions(text, registry_aliases())))


def scene_config(args: argparse.Namespace, named: Sequence[str],
                 meshes: Sequence[MeshObject] = ()) -> SceneConfig:
    """The scene to build: ``--objects`` / ``--target`` if given, else one holding the
    category the command names (when it names one; the first, when it names several).
    The user's own objects (``meshes``, from ``--object-dir``) go on the table, as many
    as the scene holds: those of the named category first."""
    objects = tuple(args.objects) if args.objects else None
    target = args.target
    if target is None and objects is None and named:
        target = named[0]
    chosen = choose_meshes(meshes, args.scene, target, len(objects or ()))
    n_objects = None
    if args.scene == "clutter":  # --objects: exactly those (and the target); else 6 in all
        extra = int(needs_target(target, objects, chosen))
        n_objects = (len(objects) + len(chosen) + extra if objects else
                     max(DEFAULT_OBJECTS, len(chosen) + extra))
        n_objects = min(n_objects, MAX_OBJECTS)
    return SceneConfig(kind=args.scene, objects=objects, target=target, n_objects=n_objects,
                       split="unseen" if args.unseen else "train",
                       arrangement=args.arrangement, meshes=chosen)


def _listed(names: Sequence[str]) -> str:
    """ "the remote controller and the tape", "the a, the b and the c"."""
    the = [f"the {n}" for n in names]
    return the[0] if len(the) == 1 else f"{', '.join(the[:-1])} and {the[-1]}"


def choose_target(named: Sequence[str], on_table: Sequence[str]) -> tuple[str | None,
                                                                          str | None]:
    """(the category the command asks for: the first it names that is on the table, None
    when none is; the line that tells the user which was taken and why, None when the
    command names one object and it is there, or names none).

    "give me the roll of tape" heard as "give me the remote on tape" names the remote
    controller and the tape: with only the tape on the table the line says the tape is
    taken, so that a "not found" after it is not a mystery."""
    named = list(dict.fromkeys(named))
    present = [c for c in named if c in set(on_table)]
    target = present[0] if present else None
    if not named:
        return None, None
    table = f"on the table: {', '.join(on_table) or 'nothing'}"
    if len(named) == 1:
        return target, (None if present else
                        f"command: the {named[0]} is not on the table ({table})")
    says = f"command: the command names {_listed(named)}; "
    if not present:
        none = "neither" if len(named) == 2 else "none of them"
        return None, says + f"{none} is on the table ({table})"
    if len(present) == 1:
        return target, says + f"the {target} is on the table: taking it"
    if len(present) == len(named):
        every = "both" if len(named) == 2 else f"all {len(named)}"
    else:
        every = f"{len(present)} of them"
    return target, says + f"{every} are on the table: taking the {target} (named first)"


def listen(audio: np.ndarray, rate: int, source: str, args: argparse.Namespace,
           phrases: Sequence[str], vocab: Vocabulary | None = None) -> Heard:
    """What the recogniser hears in ``audio`` (``vocab``: the network's words, for
    ``demo.hearing.relisten``; default: the train commands'); a
    ``demo.speech.NothingHeardError`` for a recording with no speech in it: one with no
    30-ms stretch above ``demo.speech.vad.SPEECH_RMS`` (the recogniser is not asked), or
    one the recogniser heard only filler in ("you", "you you", "thank you": what whisper
    writes for silence or hum). The recogniser is built first, so that a missing one is
    said before anything about the audio."""
    from demo.hearing import transcriber
    from demo.speech import NothingHeardError, only_filler
    from demo.speech.vad import SPEECH_RMS, holds_speech

    transcriber(args.stt, args.vosk_model, phrases)
    if not holds_speech(audio, rate):
        raise NothingHeardError(
            f"heard nothing in {source}: its {len(audio) / rate:.1f} s hold no speech (no "
            f"30-ms stretch louder than {SPEECH_RMS:g} RMS); say the command again, closer "
            "to the microphone, or type it with --text")
    heard = hear(audio, rate, args.stt, args.vosk_model, phrases, vocab=vocab)
    first = (heard.relisten or {}).get("heard", heard.transcript) or ""
    if only_filler(first):
        raise NothingHeardError(
            f"heard nothing in {source}: the recogniser wrote only {first!r}, which it "
            "writes for silence or noise, not a command; say the command again, or type "
            "it with --text")
    return heard


def transcribe_file(path: Path, args: argparse.Namespace, phrases: Sequence[str],
                    vocab: Vocabulary | None = None) -> Heard:
    """What the recogniser hears in the WAV file ``path`` (``listen``)."""
    from demo.speech import load_wav

    audio, rate = load_wav(path)
    return listen(audio, rate, str(path), args, phrases, vocab)


def transcribe_mic(args: argparse.Namespace, phrases: Sequence[str],
                   vocab: Vocabulary | None = None) -> Heard:
    """What the recogniser hears from the microphone (``listen``)."""
    from demo.speech import record

    print("listening... (speak now)")
    audio = record(seconds=args.seconds)
    return listen(audio, 16000, "the recording", args, phrases, vocab)


SPOKEN_FORMS = ("{}.", "Could you {} please?", "{} on the table.", "Please {}.")


def command_phrases() -> list[str]:
    """Phrases for the recognisers' vocabulary: the first 20 train templates over every
    alias, each pair once, in the words people add ("could you", "please", "on the
    table") for the verb-object templates; then every other train template once (its
    alias turning over), so that every word of the train commands, which are the words
    the network knows, is in some phrase ("bring me the ...", "would you mind ...").

    Ordered so that any first stretch is varied (whisper's prompt reads only the first
    190 words): the first aliases of all categories, then the second ones, and so on,
    with the template and the form turning over at each phrase."""
    from cgnet.commands import is_plural, registry_aliases, templates

    names = list(registry_aliases().values())
    aliases = [n[j] for j in range(max(map(len, names))) for n in names if j < len(n)]
    train = templates("train")
    chosen = train[:20]
    out: list[str] = []
    for r in range(len(chosen)):
        for i, alias in enumerate(aliases):
            t = chosen[(i + r) % len(chosen)]
            text = t.fill(alias).rstrip(".?!")
            if t.structure == "verb_object":
                text = SPOKEN_FORMS[(i + r) % len(SPOKEN_FORMS)].format(text[0].lower() + text[1:])
            out.append(text[0].upper() + text[1:])
    plural = [a for a in aliases if is_plural(a)]
    for k, t in enumerate(train[len(chosen):]):
        fills = [aliases[k % len(aliases)]]
        if ("{be}" in t.text or "{it}" in t.text) and not is_plural(fills[0]):
            fills.append(plural[k % len(plural)])  # the plural forms too: "are", "them"
        for alias in fills:
            text = t.fill(alias).rstrip(".?!")
            out.append(text[0].upper() + text[1:])
    return list(dict.fromkeys(out))


def save_frame(path: Path, frame_rgb: np.ndarray, record: TrialRecord) -> None:
    """The frame (scaled 2x) with the record's top 10 grasps drawn, the executed one
    highlighted (red; when the robot nudged it to come down clear, the nudged rectangle
    in orange beside it), and the command and outcome as a caption, as a PNG at ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    grasps = [Grasp.from_dict(g) for g in record.grasps]
    img = draw_grasps(frame_rgb, grasps[:10], highlight=record.chosen_grasp)
    executed = (record.gripper_pose or {}).get("executed")
    if executed:
        img = draw_grasps(img, [Grasp.from_dict(executed)], color=(255, 150, 0), thickness=2)
    img = cv2.resize(img, (img.shape[1] * 2, img.shape[0] * 2), interpolation=cv2.INTER_NEAREST)
    caption = f"{record.command!r} -> {record.outcome}"
    cv2.rectangle(img, (0, 0), (img.shape[1], 24), (255, 255, 255), -1)
    cv2.putText(img, caption[:80], (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1,
                cv2.LINE_AA)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))


def trial_stem(index: int = 0) -> str:
    """File stem of a trial's outputs: "trial", or "trial_03" in the interactive loop."""
    return "trial" if index == 0 else f"trial_{index:02d}"


def save_outputs(out: Path, frame_rgb: np.ndarray, record: TrialRecord, index: int = 0) -> None:
    """The annotated frame and the record, under ``out``."""
    stem = trial_stem(index)
    save_frame(out / f"{stem}.png", frame_rgb, record)
    (out / f"{stem}.json").write_text(record.to_json(indent=2) + "\n")


class OutputLost(OSError):
    """The outputs could not be written after the trial ran (the record was printed)."""


def write_record(path: Path, record: TrialRecord) -> None:
    """The record as JSON at ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(record.to_json(indent=2) + "\n")


def serve_once(session: DemoSession, detector: Detector, command: str, heard: Heard,
               args: argparse.Namespace, index: int = 0) -> TrialRecord:
    """Serve one command and write its outputs (``--out``, ``--json``). The paths were
    checked before the trial; should writing fail all the same (the disk filled up), the
    record is printed on stdout, so that the result is not lost, and ``OutputLost`` says
    what could not be written."""
    text = heard.transcript if heard.transcript is not None else command
    named = named_categories(text)
    target, why = choose_target(named, session.on_table)
    if why is not None:
        print(why)
    frame = session.capture()
    video = args.out / f"{trial_stem(index)}.mp4" if args.video else None
    record = session.serve(command, detector, target=target, heard=heard, video=video)
    if named:
        record = dataclasses.replace(record, extra={**record.extra, "named": named})
    try:
        if args.out is not None:
            save_outputs(args.out, frame.rgb, record, index)
        if video is not None and video.exists():
            from robots.video import contact_sheet, read_frames

            sheet = contact_sheet(read_frames(video))
            cv2.imwrite(str(args.out / f"{trial_stem(index)}_video.png"),
                        cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
        if args.json is not None:
            write_record(args.json, record)
    except OSError as e:
        print(record.to_json(indent=2))
        raise OutputLost(f"the trial ran, but its outputs could not be written ({e}); its "
                         "record is printed above") from e
    return record


def interactive(session: DemoSession, detector: Detector, args: argparse.Namespace,
                phrases: Sequence[str]) -> None:
    print("type a command (e.g. 'pass me the pliers'), press Enter to speak, 'quit' to end")
    index = 0
    while session.on_table:
        print(f"on the table: {', '.join(session.on_table)}")
        try:
            line = input("> ").strip()
        except EOFError:
            break
        if line.lower() in ("quit", "exit", "q"):
            break
        try:
            if line:
                heard, command = Heard(), line
            else:
                heard = transcribe_mic(args, phrases, getattr(detector, "vocab", None))
                command = heard.transcript or ""
            if isinstance(detector, CGNetDetector):
                detector.check(command)
        except (CommandError, OSError, ValueError, SpeechError) as e:
            print(f"error: {e}")
            continue
        index += 1
        serve_once(session, detector, command, heard, args, index)
    print("bye")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line, checked: numbers in range, object names known, output paths
    writable (``demo.cli``); a bad one is argparse's message and exit status 2."""
    p = argparse.ArgumentParser(prog="python -m demo.run", description=__doc__.split("\n")[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--text", help="a typed command")
    src.add_argument("--voice", type=Path, help="a WAV file with the spoken command")
    src.add_argument("--mic", action="store_true", help="speak the command into the microphone")
    p.add_argument("--stt", choices=STT_ENGINES, default="auto", help="speech recogniser")
    p.add_argument("--vosk-model", default=None,
                   help="vosk model directory (or set VOSK_MODEL_PATH)")
    p.add_argument("--seconds", type=cli.positive_seconds, default=None,
                   help="record this long from the microphone (default: until silence)")
    p.add_argument("--objects", type=cli.categories, default=None,
                   help="comma-separated categories in the scene")
    p.add_argument("--target", type=cli.category, default=None,
                   help="a category the scene must contain")
    p.add_argument("--scene", choices=KINDS, default="clutter")
    p.add_argument("--arrangement", choices=ARRANGEMENTS, default="scatter")
    p.add_argument("--seed", type=cli.seed, default=0, help="the scene's seed (>= 0)")
    p.add_argument("--unseen", action="store_true", help="instances of the unseen split")
    p.add_argument("--gui", action="store_true", help="open the pybullet window")
    p.add_argument("--oracle", action="store_true",
                   help="ground-truth grasps instead of CGNet (the robot's upper bound)")
    p.add_argument("--checkpoint", type=Path, default=None, help="CGNet weights (default: shipped)")
    add_inference_options(p, shape=True)
    p.add_argument("--nudge-top", type=cli.count, default=NUDGE_TOP, metavar="K",
                   help="when no ranked grasp comes down clear, search nudges of the first K "
                        f"(default {NUDGE_TOP}; 0: execute the first as it is)")
    p.add_argument("--out", type=cli.output_dir, default=None,
                   help="write pictures and the record here")
    p.add_argument("--json", type=cli.output_file, default=None,
                   help="write the trial record here")
    cli.add_object_dirs(p)
    p.add_argument("--video", action="store_true",
                   help="also write an MP4 of the execution to --out (side view)")
    args = p.parse_args(argv)
    if args.video and args.out is None:
        p.error("--video needs --out DIR")
    if args.objects or args.target:  # the scene does not wait for the command: check it now
        try:
            scene_config(args, ())
        except ObjectError as e:
            p.error(str(e))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        check_inference_options(args)  # before the weights load
        return _main(args)
    except Exception as e:  # bad input: a message, never a traceback
        if isinstance(e, (DemoError, OutputLost, *cli.user_errors())):
            print(f"error: {e}", file=sys.stderr)
            return 2
        raise


def _main(args: argparse.Namespace) -> int:
    # the detector first: the network's words decide what speech listens for again
    detector: Detector = OracleDetector() if args.oracle else \
        CGNetDetector(args.checkpoint, **inference_options(args))
    vocab = getattr(detector, "vocab", None)
    phrases: list[str] = []
    heard, command = Heard(), args.text
    if args.voice is not None or args.mic:
        phrases = command_phrases()
        heard = transcribe_file(args.voice, args, phrases, vocab) if args.voice else \
            transcribe_mic(args, phrases, vocab)
        command = heard.transcript or ""
    named = named_categories(command) if command is not None else []
    meshes = cli.load_objects(args.object_dir)
    if isinstance(detector, CGNetDetector):  # the user's objects: their looks learned once
        detector.register(meshes)
    config = scene_config(args, named, meshes)
    if isinstance(detector, CGNetDetector) and command is not None:
        detector.check(command)
    elif command is not None and not tokenize(command):  # the oracle's: no words at all
        raise CommandError("the command is empty: say or type what to pass, "
                           "e.g. 'pass me the pliers'")
    with DemoSession(config, args.seed, gui=args.gui, nudge_top=args.nudge_top) as session:
        if command is None:
            interactive(session, detector, args, phrases or command_phrases())
            return 0
        record = serve_once(session, detector, command, heard, args)
    return 0 if record.outcome != "error" else 1


if __name__ == "__main__":
    sys.exit(main())
