"""The vision unit's files: ``valvesim frames`` (a contact sheet of saved frames), ``template``
(the panel's texture) and ``noise-model`` (the geometric mode's noise, measured on the image
mode); and the contact sheet written after a run that saved frames.
"""
from __future__ import annotations

import sys
from pathlib import Path

import cv2

from models.lib.vision import PRESETS, contact_sheet, make_template
from models.vision import noise
from orchestrator.api import FRAMES_DIR
from orchestrator.cli.common import count_of, fail, out_file_problem, write_atomically
from orchestrator.errors import overwrite_problem, truncated


def cmd_frames(args) -> int:
    """A contact sheet of the frames a vision unit saved (its frames_dir)."""
    folder = Path(args.frames)
    if (folder / "frames").is_dir():
        folder = folder / "frames"
    files = sorted(folder.glob("frame_*.jpg")) if folder.is_dir() else []
    if not files:
        return fail(f"{truncated(str(args.frames), 300)}: no frame_*.jpg there; allowed: the "
                     "folder a vision unit saved its frames in (--set "
                     "'vision.frames_dir=\"DIR\"'), or a folder holding it as frames/")
    if args.every < 1:
        return fail(f"--every {args.every}: allowed: an integer >= 1")
    if args.columns < 1:
        return fail(f"--columns {args.columns}: allowed: an integer >= 1")
    out = Path(args.out) if args.out else folder.parent / "contact_sheet.png"
    if out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        return fail(f"--out {truncated(str(out), 300)}: not a .png or .jpg file name")
    if overwrite_problem(out, args.force):
        return fail(overwrite_problem(out, args.force))
    picked = files[::args.every]
    images = [cv2.imread(str(f)) for f in picked]
    bad = [f for f, im in zip(picked, images) if im is None]
    if bad:
        return fail(f"{truncated(str(bad[0]), 300)}: not an image OpenCV can read")
    sheet = contact_sheet(images, columns=min(args.columns, len(images)),
                          captions=[f.stem for f in picked])
    try:
        written = cv2.imwrite(str(out), sheet)
    except cv2.error:
        written = False
    if not written:
        return fail(f"--out {truncated(str(out), 300)}: cannot be written (a .png or .jpg name "
                     "in a writable folder)")
    print(f"{out}: {count_of(len(picked), 'frame')} of {len(files)}")
    return 0


def cmd_template(args) -> int:
    """Write the panel template of a seed (models.lib.vision.make_template) as a PNG."""
    out = Path(args.out)
    problem = out_file_problem(out, ".png", args.force, args.seed)
    if problem:
        return fail(problem)
    ok, data = cv2.imencode(".png", make_template(args.seed))
    problem = write_atomically(out, lambda tmp: tmp.write_bytes(data.tobytes()))
    if problem:
        return fail(problem)
    print(f"{out}: the panel template of seed {args.seed}")
    return 0


def cmd_noise_model(args) -> int:
    """Measure the image mode on seeded views and write the geometric mode's noise model
    (models.vision.noise)."""
    out = Path(args.out)
    problem = out_file_problem(out, ".json", args.force, args.seed)
    if problem:
        return fail(problem)
    if args.preset not in PRESETS:
        return fail(f"--preset {truncated(args.preset, 40)}: allowed: {', '.join(PRESETS)}")
    if not 200 <= args.frames <= 100_000:
        return fail(f"--frames {args.frames}: allowed: 200 to 100000 (fewer leave the model's "
                     "bins empty)")

    def progress(i, n):
        if i % 100 == 0 or i == n:
            print(f"\rnoise model: frame {i}/{n}", end="" if i < n else "\n", file=sys.stderr,
                  flush=True)
    rows = noise.measure(args.frames, args.preset, args.seed, progress=progress)
    try:
        model = noise.fit(rows, args.preset, args.seed)
    except ValueError as e:
        return fail(str(e))
    problem = write_atomically(out, lambda tmp: noise.write(model, tmp))
    if problem:
        return fail(problem)
    print(noise.summary(model))
    print(f"{out}: the noise model of {count_of(args.frames, 'frame')}, preset {args.preset}, "
          f"seed {args.seed}")
    return 0



def contact_sheet_after_run(plan, out: Path, options=None, every: int = 8,
                            columns: int = 6) -> str | None:
    """After a run with [record] frames (the ``valvesim.after_run`` hook; ``options`` unused:
    every run that saved frames gets its sheet): out/contact_sheet.png
    of every ``every``-th frame saved under out/frames (the first unit's folder when there are
    several); the summary's line, or None when the run saved no frames."""
    if not plan.frames:
        return None
    folder = Path(out) / FRAMES_DIR
    files = sorted(folder.glob("frame_*.jpg"))
    if not files and folder.is_dir():
        subs = sorted(d for d in folder.iterdir() if d.is_dir())
        files = sorted(subs[0].glob("frame_*.jpg")) if subs else []
    if not files:
        return None
    picked = [(f, cv2.imread(str(f))) for f in files[::every]]
    picked = [(f, im) for f, im in picked if im is not None]
    sheet = Path(out) / "contact_sheet.png"
    if picked and cv2.imwrite(str(sheet), contact_sheet(
            [im for _, im in picked], columns=columns, captions=[f.stem for f, _ in picked])):
        return f"frames: {folder}, contact sheet {sheet}"
    return None


def add_commands(sub) -> None:
    """The subcommands of this group, each with its arguments."""
    p = sub.add_parser("frames", help="a contact sheet of the frames a vision unit saved "
                       "(run with --set 'vision.frames_dir=\"DIR\"')")
    p.add_argument("frames", help="the frames' folder, or a folder holding it as frames/")
    p.add_argument("--every", type=int, default=8, help="every Nth frame (default 8: 2 s)")
    p.add_argument("--columns", type=int, default=6, help="thumbnails per row (default 6)")
    p.add_argument("--out", help="the sheet (default: contact_sheet.png beside the frames)")
    p.add_argument("--force", action="store_true", help="replace a sheet that exists")
    p.set_defaults(func=cmd_frames)
    p = sub.add_parser("template", help="write the panel's texture of a seed (the vision "
                       "unit's reference image) as a PNG")
    p.add_argument("--seed", type=int, default=0, help="the texture's seed (default 0)")
    p.add_argument("--out", required=True, help="the image to write (.png)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_template)
    p = sub.add_parser("noise-model", help="measure the vision unit's image mode on seeded "
                       "views and write the geometric mode's noise model (.json)")
    p.add_argument("--frames", type=int, default=1500, help="views to measure (default 1500)")
    p.add_argument("--preset", default="moderate", help="degradation preset (default moderate)")
    p.add_argument("--seed", type=int, default=0, help="the views' seed (default 0)")
    p.add_argument("--out", required=True, help="the noise model to write (.json)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(func=cmd_noise_model)
