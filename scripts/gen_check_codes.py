#!/usr/bin/env python3
"""Write docs/check-codes.md: every code ``madview check`` can report (``madview.check.all_codes()``).

    python scripts/gen_check_codes.py            # rewrite docs/check-codes.md
    python scripts/gen_check_codes.py --check    # exit 1 when the file is not up to date
    python scripts/gen_check_codes.py --stdout   # print the Markdown instead

Code, severity and meaning come from the code tables (``madview/check.py`` and the parsers'
``CODES``); what to change is kept here, in :data:`FIX`. The script fails when a code has no
advice or advice names a code that no longer exists, so the table cannot fall behind.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "check-codes.md"

#: code -> what to change
FIX: dict[str, str] = {
    # ---- loading, cross-file
    "CHECK_INTERNAL": "Nothing in your files, perhaps: report it to madview with the files. The other checks still ran.",
    "FILE_MISSING": "Add the file the message names, or fix the name that points at it (paths are relative to the "
    "race folder, matched case-insensitively).",
    "FILE_UNREADABLE": "Check the file's permissions and the disk; copy the file again.",
    "MESH_MISSING": "Add the .geo the level names, or fix its `pMeshFileN` path in the .lod.",
    "PATH_NOT_RACE_RELATIVE": "Write the path relative to the race folder (the folder holding the .shp), e.g. `Foo\\Rl0\\LOD0\\Foo.geo` rather than `R1\\Foo\\Rl0\\LOD0\\Foo.geo`.",
    "TEXTURE_MISSING": "Put `<TEXTURE>.lif` beside the mesh, or fix the material's texture name.",
    "MAD_MISSING": "Put `<ShipName>.mad` beside the .shp, or remove `BindAnimations`.",
    "MAD_NOT_BOUND": "Add a line `BindAnimations TRUE` to the .shp (any value), or delete the unused .mad.",
    "SHP_ANIMS_WITHOUT_MAD": "Add the ship's .mad beside the .shp, or remove the `Mad*` lines.",
    "SHP_ANIM_MISSING": "Rename the animation in the .shp or the .mad so the two agree (letter case does not "
    "matter); the message lists the names the .mad has.",
    "SHP_STARTINFO_ANIM_MISSING": "Name an animation the .mad has in `MadStartInfo`, or set that flag to 0.",
    "TRACK_UNBOUND": "Rename the track to the mesh object's exact name (case-sensitive, `(n)` suffixes included), "
    "or delete the track.",
    "OBJECT_NOT_ANIMATED": "Nothing, if those parts should never move; otherwise give them tracks.",
    "REST_POSE_JUMP": "Make the open clip's last key (the close clip's first; for the door, open's first and close's "
    "last) equal the object's rest matrix in the mesh, or change the mesh's rest pose to the open pose.",
    # ---- the .big archive named on the command line
    "BIG_UNREADABLE": "Rebuild the archive (biggie); the message names the entry and field that are wrong.",
    "BIG_UNSAFE_NAME": "Store the file under a plain relative name (`R1\\Ship.shp`: no `..`, drive, `:` or "
    "leading `\\`), or drop it from the archive.",
    "BIG_NAME_TERMINATOR": "Nothing for the game; rebuild the archive with biggie to be safe with other tools.",
    "BIG_COMPRESSION_TYPE": "Rebuild the archive so every entry is type 0 (stored) or 1 (LZSS).",
    "BIG_NOT_SORTED": "Rebuild the archive with biggie (it sorts the TOC by CRC), or clear bit 0 of the flags "
    "so the game searches the TOC linearly.",
    "BIG_CRC_MISMATCH": "Rebuild the archive with biggie: it computes each name's CRCs.",
    "BIG_CRC_SDL_ONLY": "For Relic's game, rebuild with Relic's biggie (its CRC leaves out an odd-length name's "
    "last character); or rename those files to even-length names. Nothing if the mod is for HomeworldSDL only.",
    "BIG_DUPLICATE_NAME": "Remove the entry the game does not read, or rename it (names differing only in case or "
    "slashes are one name to the game).",
    "BIG_CRC_COLLISION": "Rename one of the two files (an odd-length name's last character is not in its CRC, so "
    "`Note.txt` and `Note.txu` collide).",
    # ---- .mad rules
    "MAD_NO_START_KEY": "Key every object of the animation at exactly its first frame (keys at frame / fps).",
    "MAD_NO_END_KEY": "Key every object of the animation at exactly its last frame.",
    "MAD_WINDOW_OVERLAP": "Move the animations apart on the timeline, one stationary frame between them.",
    "MAD_WINDOW_GAP": "Usually nothing (a shared key plays fine); leave one frame between animations to be safe.",
    "MAD_PADDING_MISSING": "Export again; a hand-made file needs key 0 at -1 s and a last key at the table's last "
    "animation's end + 1 s, each repeating its neighbouring real key.",
    "MAD_PADDING": "Set key 0 to time -1 and the last key to the table's last animation's end + 1, each a copy "
    "of its neighbouring real key.",
    "MAD_TCB_RANGE": "Keep tension, continuity and bias between -1 and +1.",
    "MAD_ANIM_NAME_EMPTY": "Name the animation.",
    "MAD_ANIM_NAME_DUP": "Rename one of them (names compare case-insensitively).",
    "MAD_TRACK_NAME_DUP": "Merge the two tracks or delete the second.",
    "MAD_BITS_RANGE": "Clear the bits above the number of animations (or add the animations).",
    "MAD_TRACK_UNUSED": "Add the track to an animation, or delete it.",
    "MAD_EMPTY_WINDOW": "Give the animation at least one frame, or delete it.",
    # ---- .mad reader
    "MAD_TRUNCATED": "The file is cut short: export or copy it again.",
    "MAD_IDENT": "This is not a .mad: export the animation again.",
    "MAD_VERSION": "Export with a tool that writes version 0.91.",
    "MAD_ANIM_COUNT": "Keep at most 32 animations in one .mad (one animationBits bit each).",
    "MAD_OBJ_COUNT": "The track count is damaged: export again.",
    "MAD_OBJ_PATH": "The track table offset is damaged: export again.",
    "MAD_STRING_BLOCK": "The string block length is damaged: export again.",
    "MAD_STRING_BLOCK_OFFSET": "Write the string block last and make the header offset point at it (export again).",
    "MAD_FPS": "Set framesPerSecond to the authoring rate (usually 30).",
    "MAD_STRING": "A name offset is damaged: export again.",
    "MAD_ANIM_TIMES": "Give the animation finite start and end times, start <= end.",
    "MAD_KEY_COUNT": "Every track needs its keys plus the two padding keys: export again.",
    "MAD_KEY_OFFSET": "A key data offset is damaged: export again.",
    "MAD_KEY_ORDER": "Make every track's key times strictly increasing (no two keys on one frame).",
    "MAD_NOT_FINITE": "Replace the NaN or infinite key value (the message gives the track, key and channel).",
    "MAD_NAME_CRC": "Nothing (the game recomputes it); a writer should store the CRC or 0.",
    "MAD_INTERNAL": "Report it to madview with the file.",
    # ---- .geo reader
    "GEO_TRUNCATED": "The mesh is cut short: export or copy it again.",
    "GEO_IDENT": "This is not a .geo/.peo: export the mesh again.",
    "GEO_VERSION": "Export with a tool that writes version 0x402.",
    "GEO_OBJ_COUNT": "The object count is damaged: export again.",
    "GEO_MAT_COUNT": "The material counts are damaged: export again.",
    "GEO_MAT_OFFSET": "The material list offset is damaged: export again.",
    "GEO_STRING": "A name offset is damaged: export again.",
    "GEO_NO_NAME": "Name every object of the mesh.",
    "GEO_COUNT": "An object's counts are damaged: export again.",
    "GEO_LIST_OFFSET": "An object's list offsets are damaged: export again.",
    "GEO_BAD_LINK": "Fix the hierarchy links (0, or 68 + 112 x object index): export again.",
    "GEO_BAD_MATRIX": "Give the object a finite local matrix.",
    "GEO_HIERARCHY": "Give every object one parent, without cycles: export again.",
    "GEO_VERTEX_INDEX": "Remove or fix the polygons that use vertices the object does not have.",
    "GEO_MATERIAL_INDEX": "Give those polygons a material the mesh has.",
    "GEO_NORMAL_INDEX": "Recompute the normals (export again).",
    "GEO_NONFINITE_VERTEX": "Replace the NaN or infinite vertex positions.",
    "GEO_MOTHER_MISMATCH": "Make pMother agree with the daughter/sister links (export again).",
    "GEO_UNREACHABLE_OBJECT": "Link the objects under object 0 or its sisters, or delete them.",
    "GEO_INTERNAL": "Report it to madview with the file.",
    # ---- .lif reader
    "LIF_TRUNCATED": "The texture is cut short: convert or copy it again.",
    "LIF_IDENT": "This is not a .lif: convert the image again.",
    "LIF_VERSION": "Convert with a tool that writes version 0x104.",
    "LIF_SIZE": "Give the texture a width and height between 1 and 16384.",
    "LIF_OFFSET": "A table offset is damaged: convert the image again.",
    "LIF_LAYOUT": "Usually nothing; overlapping tables (warning) mean a damaged file: convert it again.",
    "LIF_TEAM_OFFSET": "Clear the team-colour flag, or write the team-effect table and its offset.",
    "LIF_TEAM_UNUSED": "Set the team-colour flag (0x10 base, 0x20 stripe) if the ship should take team colours; "
    "else drop the table.",
    "LIF_INTERNAL": "Report it to madview with the file.",
    # ---- .shp
    "SHP_NO_LODFILE": "Add `LODFile <ShipName>.lod` (relative to the race folder).",
    "SHP_GROUP_MISSING": "Write every group: `count, names...` four times (two for the door), `0` for an empty "
    "group, e.g. `1, Open, 1, Close, 0, 0`.",
    "SHP_GROUP_COUNT": "Put a count (0 or more) before each group's names; check the previous group's count.",
    "SHP_GROUP_SHORT": "Lower the count to the names that follow, or add the missing names.",
    "SHP_GROUP_EXTRA": "Raise the count of the group the names belong to, or remove the extra tokens.",
    "SHP_NAME_SPACE": "Rename the animation without spaces (e.g. `Mech_Open`), in the .shp and the .mad.",
    "SHP_TAB_SEPARATOR": "Separate counts and names with commas or spaces, not tabs.",
    "SHP_DOCK_COUNT_SWAP": "Give the wings-open and wings-close groups the same number of names (repeat a name).",
    "SHP_DOCK_SWAP_OVERRUN": "Give the wings-open and wings-close groups the same number of names.",
    "SHP_NO_BIND": "Add `BindAnimations TRUE`, or remove the `Mad*` lines.",
    "SHP_BIND_VALUE": "To turn animations off, delete the `BindAnimations` line; any value turns them on.",
    "SHP_BIND_UNUSED": "Add the `Mad*` animation lists, or remove `BindAnimations`.",
    "SHP_THRESHOLD_PARSE": "Write a plain decimal number with a `.`, e.g. `0.5`.",
    "SHP_THRESHOLD_RANGE": "Use a health fraction between 0 and 1.",
    "SHP_DAMAGED_UNUSED": "Set `madGunOpenDamagedHealthThreshold` / `madWingOpenDamagedHealthThreshold` to the "
    "health fraction below which the damaged clips play, or drop them.",
    "SHP_STARTINFO_SCANF": "Write `flag1 , name1 , flag2 , name2` with spaces around the commas and names "
    "without spaces.",
    "SHP_STARTINFO_LOST": "Write `flag1 , name1 , flag2 , name2` with spaces around the commas.",
    "SHP_STARTINFO_FORMAT": "Write all four fields, `flag1 , name1 , flag2 , name2`.",
    "SHP_STARTINFO_FLAG": "Use 1 (on) or 0 (off).",
    "SHP_KEY_CASE": "Spell the key exactly as the message says (keys are case-sensitive).",
    "SHP_UNKNOWN_KEY": "Fix the key's spelling (the message suggests one), or delete the line.",
    "SHP_DUPLICATE_KEY": "Delete all but one of the lines (the game uses the last).",
    "SHP_TOO_MANY_TOKENS": "Fix the line: a real animation list holds a few names; is a line break missing?",
    # ---- text scripts (.shp, .lod)
    "SCRIPT_NON_ASCII": "Use plain ASCII in keys, values and paths.",
    "SCRIPT_TRAILING_COMMENT": "Nothing, if the comment is meant; else remove the `;` or `//` from the value.",
    "SCRIPT_NUL_BYTE": "Remove the NUL byte (is the file really text?).",
    "SCRIPT_LONG_LINE": "Break the line up or remove it: is the file really a script (a real line is under a "
    "few hundred characters)?",
    "SCRIPT_TOO_MANY_LINES": "Remove the extra lines: is the file really a script (a real one has a few hundred)?",
    "SCRIPT_CR_LINE_ENDS": "Save the file with CRLF or LF line ends.",
    "SCRIPT_BOM": "Save the file without a byte-order mark (plain ASCII/ANSI).",
    "SCRIPT_NO_KEY": "Put the key before the `=`, or delete the line.",
    # ---- .lod
    "LOD_NO_LEVELS": "Write `type0 Mesh` and `pMeshFile0 <race-relative path to the .geo>`.",
    "LOD_LEVEL_GAP": "Number the levels from 0 without gaps.",
    "LOD_TYPE_UNKNOWN": "Write one of Mesh, TinySprite, SubPixel, Function, NULL.",
    "LOD_NO_MESHFILE": "Add `pMeshFileN` for the Mesh level.",
    "LOD_LEVEL0_NOT_MESH": "Make level 0 a Mesh level with `pMeshFile0`.",
    "LOD_EXTRA_LEVEL": "Remove the levels above 5.",
    "LOD_NUMBER": "Write a plain decimal number.",
    "LOD_SCALAR_RANGE": "Use 0 or more (1.0 = as the texture's team-effect bytes say).",
    "LOD_KEY_CASE": "Spell the key exactly as the message says (keys are case-sensitive).",
    "LOD_DUPLICATE_KEY": "Delete all but one of the lines (the last wins).",
}

SEVERITY_NOTE = (
    "Severities: **error**: the game crashes, aborts or reads garbage (`madview check` exits 1); "
    "**warning**: it plays wrongly; **info**: worth knowing. A few codes take a lesser or greater "
    "severity in some cases; the meaning says when."
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render() -> str:
    sys.path.insert(0, str(ROOT))
    from madview.check import all_codes

    codes = all_codes()
    missing = sorted(set(codes) - set(FIX))
    stale = sorted(set(FIX) - set(codes))
    if missing or stale:
        raise SystemExit(
            "gen_check_codes: "
            + (f"no advice in FIX for {', '.join(missing)}" if missing else "")
            + ("; " if missing and stale else "")
            + (f"advice for codes that do not exist: {', '.join(stale)}" if stale else "")
        )
    lines = [
        "# `madview check` codes",
        "",
        "<!-- generated by scripts/gen_check_codes.py from madview.check.all_codes(); do not edit by hand -->",
        "",
        SEVERITY_NOTE,
        "",
        "| Code | Severity | Meaning | What to change |",
        "|---|---|---|---|",
    ]
    for code, (severity, meaning) in codes.items():
        lines.append(f"| `{code}` | {severity} | {_cell(meaning)} | {_cell(FIX[code])} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="exit 1 when docs/check-codes.md is not up to date")
    g.add_argument("--stdout", action="store_true", help="print the table instead of writing the file")
    args = ap.parse_args(argv)
    text = render()
    if args.stdout:
        sys.stdout.write(text)
        return 0
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if current != text:
            print(
                f"{OUT.relative_to(ROOT)} is out of date: run python scripts/gen_check_codes.py",
                file=sys.stderr,
            )
            return 1
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text, encoding="utf-8")
    print(
        f"wrote {OUT.relative_to(ROOT)} ({sum(line.startswith('| `') for line in text.splitlines())} codes)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
