"""Findings, and the one registry of their codes.

A :class:`Finding` is something a checker, a tolerant parser or the animation core reports
without failing. Every code any part of madview reports is defined once, in :data:`REGISTRY`
below: its severity (and the others it may take in some cases), what it means, what to change,
and the area of madview that reports it. ``madview check --codes`` lists it,
``scripts/gen_check_codes.py`` writes ``docs/check-codes.md`` from it, and the parsers' own
``CODES`` tables are views of it (:func:`codes_in`).

Severities: *error*: the game crashes, aborts or reads garbage (or the file is corrupt);
*warning*: the player sees it play wrongly; *info*: worth knowing, nothing the player sees.

Findings about geometry or motion carry how far (``jump_units``: the largest distance a vertex
moves, in mesh units), how much (``jump_deg``: the largest rotation) and how many pixels that is
(``jump_px``) when the clip's bounding sphere fills a 1000-pixel view.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import NamedTuple

ERROR = "error"  # the game crashes, aborts or reads garbage
WARNING = "warning"  # the game plays it wrongly
INFO = "info"

SEVERITIES = (ERROR, WARNING, INFO)
RANK = {INFO: 0, WARNING: 1, ERROR: 2}

#: the framing the pixel sizes refer to: the clip's bounding sphere fills this many pixels
FRAMING_PX = 1000.0
#: a motion finding is a warning from this many pixels at that framing (below: info at most)
VISIBLE_PX = 1.0


@dataclass
class Finding:
    code: str
    severity: str
    message: str
    file: str | None = None
    line: int | None = None
    offset: int | None = None
    objects: list[str] = field(default_factory=list)
    animation: str | None = None
    #: geometry / motion findings: how far, how much, how many pixels at a 1000-px framing
    jump_units: float | None = None
    jump_deg: float | None = None
    jump_px: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def __str__(self) -> str:
        loc = self.file or ""
        if self.line is not None:
            loc += f":{self.line}"
        elif self.offset is not None:
            loc += f":{self.offset:#x}"
        return f"{loc}: {self.severity} {self.code}: {self.message}"


class Code(NamedTuple):
    """One registered code. Indexing keeps the old ``(severity, text)`` tables working."""

    severity: str  # the usual severity
    text: str  # what it means
    fix: str  # what to change
    area: str  # who reports it: a key of AREAS
    also: tuple[str, ...] = ()  # other severities it takes in some cases (the text says when)
    code: str = ""
    #: how the pixel size of a motion finding decides it: "severity" (warning from VISIBLE_PX,
    #: info below), "report" (reported only from VISIBLE_PX), "noise" (not reported under the
    #: noise floor); "" for findings without pixel numbers
    px: str = ""

    @property
    def severities(self) -> tuple[str, ...]:
        return (self.severity, *self.also)


REGISTRY: dict[str, Code] = {}

AREAS = {
    "ship": "loading a ship: its files and how they fit together",
    "check": "madview check's rules across files (motion, the game's clock, start poses)",
    "shp": ".shp ship scripts",
    "script": "text scripts (.shp and .lod)",
    "lod": ".lod level-of-detail scripts",
    "mad": "the .mad reader: the file against its header",
    "mad-rule": "madview check's rules for a .mad (PLAYBACK.md §6)",
    "geo": ".geo/.peo meshes",
    "lif": ".lif textures",
    "big": ".big archives named on the command line",
    "anim": "the animation core (reported while a clip plays: pose, render, viewer)",
    "viewer": "the viewer itself",
}


def _c(
    code: str, area: str, severity: str, text: str, fix: str, also: tuple[str, ...] = (), px: str = ""
) -> None:
    if code in REGISTRY:
        raise ValueError(f"finding code {code} registered twice")
    if area not in AREAS:
        raise ValueError(f"finding code {code}: unknown area {area!r}")
    if px not in ("", "severity", "report", "noise"):
        raise ValueError(f"finding code {code}: px {px!r}")
    REGISTRY[code] = Code(severity, text, fix, area, tuple(also), code, px)


def code_info(code: str) -> Code:
    """The registered code (KeyError for an unregistered one: register it below)."""
    return REGISTRY[code]


def codes_in(*areas: str) -> dict[str, tuple[str, str]]:
    """The codes these areas report as ``code -> (severity, meaning)``: a parser's ``CODES``
    table, a view of the registry (:data:`REGISTRY` has the rest of each code)."""
    return {c: (v.severity, v.text) for c, v in REGISTRY.items() if v.area in areas}


def all_codes() -> dict[str, Code]:
    """Every code, sorted."""
    return dict(sorted(REGISTRY.items()))


def make(code: str, message: str, severity: str | None = None, **kw) -> Finding:
    """A finding with its registered severity (or ``severity``, which must be one it may take)."""
    info = REGISTRY[code]
    sev = info.severity if severity is None else severity
    if sev not in info.severities:
        raise ValueError(f"{code} cannot be {sev} (registered: {', '.join(info.severities)})")
    return Finding(code, sev, message, **kw)


def px_severity(px: float | None, visible: float = VISIBLE_PX) -> str:
    """warning when the player sees it (>= ``visible`` px at the 1000-px framing), else info."""
    return WARNING if px is not None and px >= visible else INFO


def by_severity(findings) -> list[tuple[str, list]]:
    """``[(severity, findings)]``, errors first, then warnings, then info (file order kept
    within each); severities with no finding are left out. The viewer's Check panel uses it."""
    groups: dict[str, list] = {s: [] for s in SEVERITIES}
    for f in findings:
        groups.setdefault(getattr(f, "severity", INFO), []).append(f)
    return [(s, fs) for s, fs in groups.items() if fs]


# =========================================================================== the registry
# _c(code, area, usual severity, what it means, what to change[, other severities])

# ---- ship
_c(
    "CHECK_INTERNAL",
    "ship",
    ERROR,
    "madview failed while checking this ship (a bug in madview: please report it)",
    "Nothing in your files, perhaps: report it to madview with the files. The other checks still ran.",
)
_c(
    "FILE_MISSING",
    "ship",
    ERROR,
    "a file the ship needs is not found",
    "Add the file the message names, or fix the name that points at it (paths are relative to the race folder, matched case-insensitively).",
)
_c(
    "FILE_UNREADABLE",
    "ship",
    ERROR,
    "a file is there but cannot be read (an I/O or permission error, or a read error without a code of its own)",
    "Check the file's permissions and the disk; copy the file again.",
)
_c(
    "MESH_MISSING",
    "ship",
    ERROR,
    "a level of detail names a mesh file that is not found",
    "Add the .geo the level names, or fix its `pMeshFileN` path in the .lod.",
)
_c(
    "PATH_NOT_RACE_RELATIVE",
    "ship",
    WARNING,
    "a LODFile or pMeshFile path is found only from the data root, not relative to the race directory where the game looks",
    "Write the path relative to the race folder (the folder holding the .shp), e.g. `Foo\\Rl0\\LOD0\\Foo.geo` rather than `R1\\Foo\\Rl0\\LOD0\\Foo.geo`.",
)
_c(
    "REST_POSE_JUMP",
    "check",
    WARNING,
    "an open clip does not end (or a close clip does not start) on the rest pose: the ship jumps where the game meets the rest pose (warning from 1 px at a 1000-px framing of the ship; info below)",
    "Make the open clip's last key (the close clip's first; for the door, open's first and close's last) equal the object's rest matrix in the mesh, or change the mesh's rest pose to the open pose.",
    also=(INFO,),
    px="severity",
)
_c(
    "SHP_ANIMS_WITHOUT_MAD",
    "ship",
    ERROR,
    "the .shp lists Mad* animations but no .mad is loaded",
    "Add the ship's .mad beside the .shp, or remove the `Mad*` lines.",
)
_c(
    "SHP_ANIM_MISSING",
    "ship",
    ERROR,
    "a .shp directive names an animation the .mad lacks: the game aborts",
    "Rename the animation in the .shp or the .mad so the two agree (letter case does not matter); the message lists the names the .mad has.",
)
_c(
    "SHP_STARTINFO_ANIM_MISSING",
    "ship",
    ERROR,
    "MadStartInfo names an animation the .mad lacks: the game aborts",
    "Name an animation the .mad has in `MadStartInfo`, or set that flag to 0.",
)
_c(
    "TEXTURE_MISSING",
    "ship",
    WARNING,
    "a material names a texture whose .lif is not found",
    "Put `<TEXTURE>.lif` beside the mesh, or fix the material's texture name.",
)
_c(
    "TRACK_UNBOUND",
    "ship",
    WARNING,
    "a track binds to no mesh object (names are case-sensitive); info when it takes part in no animation",
    "Rename the track to the mesh object's exact name (case-sensitive, `(n)` suffixes included), or delete the track.",
    also=(INFO,),
)

# ---- shp
_c(
    "SHP_BIND_UNUSED",
    "shp",
    INFO,
    "BindAnimations without any Mad* key: the .mad loads but nothing plays",
    "Add the `Mad*` animation lists, or remove `BindAnimations`.",
)
_c(
    "SHP_BIND_VALUE",
    "shp",
    INFO,
    "BindAnimations with a value like 0/FALSE: the value is ignored, it still binds",
    "To turn animations off, delete the `BindAnimations` line; any value turns them on.",
)
_c(
    "SHP_DAMAGED_UNUSED",
    "shp",
    INFO,
    "damaged groups listed but the threshold is 0: they are never chosen",
    "Set `madGunOpenDamagedHealthThreshold` / `madWingOpenDamagedHealthThreshold` to the health fraction below which the damaged clips play, or drop them.",
)
_c(
    "SHP_DOCK_COUNT_SWAP",
    "shp",
    WARNING,
    "MadDockAnims open and close groups have different counts: the game swaps them",
    "Give the wings-open and wings-close groups the same number of names (repeat a name).",
)
_c(
    "SHP_DOCK_SWAP_OVERRUN",
    "shp",
    ERROR,
    "after the Dock count swap the game reads more names than a group has",
    "Give the wings-open and wings-close groups the same number of names.",
)
_c(
    "SHP_DUPLICATE_KEY",
    "shp",
    WARNING,
    "a key madview uses appears more than once: the last one wins",
    "Delete all but one of the lines (the game uses the last).",
)
_c(
    "SHP_GROUP_COUNT",
    "shp",
    ERROR,
    "a token where a group count is expected is not a non-negative integer",
    "Put a count (0 or more) before each group's names; check the previous group's count.",
)
_c(
    "SHP_GROUP_EXTRA",
    "shp",
    WARNING,
    "tokens after the last group: the game ignores them",
    "Raise the count of the group the names belong to, or remove the extra tokens.",
)
_c(
    "SHP_GROUP_MISSING",
    "shp",
    ERROR,
    "an animation list ends before all its groups (4, or 2 for the door): the game crashes",
    "Write every group: `count, names...` four times (two for the door), `0` for an empty group, e.g. `1, Open, 1, Close, 0, 0`.",
)
_c(
    "SHP_GROUP_SHORT",
    "shp",
    ERROR,
    "a group's count is larger than the names that follow: the game reads past the list",
    "Lower the count to the names that follow, or add the missing names.",
)
_c(
    "SHP_KEY_CASE",
    "shp",
    WARNING,
    "a key madview uses, spelt with other letter case: keys are case-sensitive, it is ignored",
    "Spell the key exactly as the message says (keys are case-sensitive).",
)
_c(
    "SHP_NAME_SPACE",
    "shp",
    ERROR,
    "an animation name with a space: the game splits it into two tokens",
    "Rename the animation without spaces (e.g. `Mech_Open`), in the .shp and the .mad.",
)
_c(
    "SHP_NO_BIND",
    "shp",
    WARNING,
    "Mad* keys without BindAnimations: the game ignores them",
    "Add `BindAnimations TRUE`, or remove the `Mad*` lines.",
)
_c(
    "SHP_NO_LODFILE",
    "shp",
    ERROR,
    "no LODFile key (or an empty one): the ship has no levels of detail",
    "Add `LODFile <ShipName>.lod` (relative to the race folder).",
)
_c("SHP_STARTINFO_FLAG", "shp", WARNING, "a MadStartInfo flag other than 0 or 1", "Use 1 (on) or 0 (off).")
_c(
    "SHP_STARTINFO_FORMAT",
    "shp",
    INFO,
    "MadStartInfo is not in the form 'f1 , name1 , f2 , name2' but reads as meant",
    "Write all four fields, `flag1 , name1 , flag2 , name2`.",
)
_c(
    "SHP_STARTINFO_LOST",
    "shp",
    WARNING,
    "MadStartInfo as scanf reads it loses a flag or name the author wrote",
    "Write `flag1 , name1 , flag2 , name2` with spaces around the commas.",
)
_c(
    "SHP_STARTINFO_SCANF",
    "shp",
    ERROR,
    "MadStartInfo as scanf reads it gives a set flag a mangled or unread name",
    "Write `flag1 , name1 , flag2 , name2` with spaces around the commas and names without spaces.",
)
_c(
    "SHP_TAB_SEPARATOR",
    "shp",
    WARNING,
    "a tab inside an animation list: tabs are not separators, the tab stays in a token",
    "Separate counts and names with commas or spaces, not tabs.",
)
_c(
    "SHP_THRESHOLD_PARSE",
    "shp",
    WARNING,
    "a damaged-health threshold that is not a plain number",
    "Write a plain decimal number with a `.`, e.g. `0.5`.",
)
_c(
    "SHP_THRESHOLD_RANGE",
    "shp",
    WARNING,
    "a damaged-health threshold outside 0..1",
    "Use a health fraction between 0 and 1.",
)
_c(
    "SHP_TOO_MANY_TOKENS",
    "shp",
    ERROR,
    "an animation list of more than 65,536 tokens: madview reads only the first ones (a hostile or broken file)",
    "Fix the line: a real animation list holds a few names; is a line break missing?",
)
_c(
    "SHP_UNKNOWN_KEY",
    "shp",
    WARNING,
    "an unknown Mad* key, or one close to a key madview uses: probably misspelt",
    "Fix the key's spelling (the message suggests one), or delete the line.",
)

# ---- script
_c(
    "SCRIPT_BOM",
    "script",
    WARNING,
    "a UTF-8 byte-order mark at the start: the game reads it as part of the first key",
    "Save the file without a byte-order mark (plain ASCII/ANSI).",
)
_c(
    "SCRIPT_CR_LINE_ENDS",
    "script",
    WARNING,
    "bare CR line ends: the game only splits lines on LF, so those lines run together",
    "Save the file with CRLF or LF line ends.",
)
_c(
    "SCRIPT_NON_ASCII",
    "script",
    INFO,
    "non-ASCII bytes on a line (read as latin-1 bytes; in a key or value they must match exactly)",
    "Use plain ASCII in keys, values and paths.",
)
_c(
    "SCRIPT_NO_KEY",
    "script",
    INFO,
    "a line that starts with '=': it has no key and is ignored",
    "Put the key before the `=`, or delete the line.",
)
_c(
    "SCRIPT_NUL_BYTE",
    "script",
    WARNING,
    "a NUL byte on a line: the game's C string ends there, the rest of the line is lost",
    "Remove the NUL byte (is the file really text?).",
)
_c(
    "SCRIPT_LONG_LINE",
    "script",
    ERROR,
    "a line longer than 1,048,576 characters: madview reads only its start (no real script has one)",
    "Break the line up or remove it: is the file really a script (a real line is under a few hundred characters)?",
)
_c(
    "SCRIPT_TOO_MANY_LINES",
    "script",
    ERROR,
    "more than 100,000 lines: madview reads only the first ones (no real script has that many)",
    "Remove the extra lines: is the file really a script (a real one has a few hundred)?",
)
_c(
    "SCRIPT_TRAILING_COMMENT",
    "script",
    INFO,
    "a ';' or '//' comment after a value: the value is cut there",
    "Nothing, if the comment is meant; else remove the `;` or `//` from the value.",
)

# ---- lod
_c(
    "LOD_DUPLICATE_KEY",
    "lod",
    WARNING,
    "a .lod key written more than once: the last one wins",
    "Delete all but one of the lines (the last wins).",
)
_c(
    "LOD_EXTRA_LEVEL",
    "lod",
    INFO,
    "keys for a level above 5: at most 6 levels are read",
    "Remove the levels above 5.",
)
_c(
    "LOD_KEY_CASE",
    "lod",
    WARNING,
    "a .lod key spelt with other letter case: keys are case-sensitive, it is ignored",
    "Spell the key exactly as the message says (keys are case-sensitive).",
)
_c(
    "LOD_LEVEL0_NOT_MESH",
    "lod",
    WARNING,
    "level 0 is not a Mesh: nothing is drawn up close",
    "Make level 0 a Mesh level with `pMeshFile0`.",
)
_c(
    "LOD_LEVEL_GAP",
    "lod",
    WARNING,
    "a level without typeN while later levels are written: the list ends there",
    "Number the levels from 0 without gaps.",
)
_c(
    "LOD_NO_LEVELS",
    "lod",
    ERROR,
    "no usable level 0 (type0, and pMeshFile0 for a Mesh): the ship has nothing to draw",
    "Write `type0 Mesh` and `pMeshFile0 <race-relative path to the .geo>`.",
)
_c(
    "LOD_NO_MESHFILE",
    "lod",
    WARNING,
    "a Mesh level without pMeshFileN: the list ends there",
    "Add `pMeshFileN` for the Mesh level.",
)
_c(
    "LOD_NUMBER",
    "lod",
    WARNING,
    "a number that is not a plain number: the game reads its leading number, or 0",
    "Write a plain decimal number.",
)
_c(
    "LOD_SCALAR_RANGE",
    "lod",
    WARNING,
    "a negative baseScalar/stripeScalar: team colour would be subtracted",
    "Use 0 or more (1.0 = as the texture's team-effect bytes say).",
)
_c(
    "LOD_TYPE_UNKNOWN",
    "lod",
    WARNING,
    "a typeN naming none of Mesh/TinySprite/SubPixel/Function/NULL: the list ends",
    "Write one of Mesh, TinySprite, SubPixel, Function, NULL.",
)

# ---- mad
_c(
    "MAD_ANIM_COUNT",
    "mad",
    ERROR,
    "nAnimations is outside 0..32 (more than 32 animations) or the table runs past the file",
    "Keep at most 32 animations in one .mad (one animationBits bit each).",
)
_c(
    "MAD_ANIM_NAME_DUP",
    "mad-rule",
    WARNING,
    "two animations have the same name (case-insensitive): the game finds the first",
    "Rename one of them (names compare case-insensitively).",
)
_c("MAD_ANIM_NAME_EMPTY", "mad-rule", WARNING, "an animation has an empty name", "Name the animation.")
_c(
    "MAD_ANIM_TIMES",
    "mad",
    ERROR,
    "an animation's start or end time is not finite, or it starts after it ends",
    "Give the animation finite start and end times, start <= end.",
)
_c(
    "MAD_BITS_RANGE",
    "mad-rule",
    INFO,
    "a track's animationBits name animations the file does not have",
    "Clear the bits above the number of animations (or add the animations).",
)
_c(
    "MAD_EMPTY_WINDOW",
    "mad-rule",
    WARNING,
    "an animation's start and end times are equal",
    "Give the animation at least one frame, or delete it.",
)
_c(
    "MAD_FPS",
    "mad",
    WARNING,
    "framesPerSecond is not a positive number",
    "Set framesPerSecond to the authoring rate (usually 30).",
)
_c(
    "MAD_IDENT",
    "mad",
    ERROR,
    "the .mad does not start with 'Mellonn': not a MAD file",
    "This is not a .mad: export the animation again.",
)
_c(
    "MAD_INTERNAL",
    "mad",
    ERROR,
    "the .mad could not be read for a reason the reader did not foresee (a madview bug)",
    "Report it to madview with the file.",
)
_c(
    "MAD_KEY_COUNT",
    "mad",
    ERROR,
    "a track has fewer than 2 keys, or more than the file can hold",
    "Every track needs its keys plus the two padding keys: export again.",
)
_c(
    "MAD_KEY_OFFSET",
    "mad",
    ERROR,
    "a track's times/parameters/channel offset runs past the end of the file",
    "A key data offset is damaged: export again.",
)
_c(
    "MAD_KEY_ORDER",
    "mad",
    ERROR,
    "a track's key times are not strictly increasing",
    "Make every track's key times strictly increasing (no two keys on one frame).",
)
_c(
    "MAD_MISSING",
    "ship",
    ERROR,
    "BindAnimations is set but the .mad is not found",
    "Put `<ShipName>.mad` beside the .shp, or remove `BindAnimations`.",
)
_c(
    "MAD_NAME_CRC",
    "mad",
    INFO,
    "a track's stored nameCRC is not the CRC of its name (the game recomputes it)",
    "Nothing (the game recomputes it); a writer should store the CRC or 0.",
)
_c(
    "MAD_NOT_BOUND",
    "ship",
    WARNING,
    "a .mad exists beside the .shp but BindAnimations is missing: the game ignores it",
    "Add a line `BindAnimations TRUE` to the .shp (any value), or delete the unused .mad.",
)
_c(
    "MAD_NOT_FINITE",
    "mad",
    ERROR,
    "a key time, TCB value or channel value is NaN or infinite",
    "Replace the NaN or infinite key value (the message gives the track, key and channel).",
)
_c(
    "MAD_NO_END_KEY",
    "mad-rule",
    WARNING,
    "a participating track has no key exactly at the animation's end",
    "Key every object of the animation at exactly its last frame.",
)
_c(
    "MAD_NO_START_KEY",
    "mad-rule",
    ERROR,
    "a participating track has no key exactly (float-equal) at the animation's start: the game reads past its arrays",
    "Key every object of the animation at exactly its first frame (keys at frame / fps).",
)
_c(
    "MAD_OBJ_COUNT",
    "mad",
    ERROR,
    "nObjects is negative or the track records cannot fit in the file",
    "The track count is damaged: export again.",
)
_c(
    "MAD_OBJ_PATH",
    "mad",
    ERROR,
    "objPath points into the header/animation table or past the end of the file",
    "The track table offset is damaged: export again.",
)
_c(
    "MAD_PADDING",
    "mad-rule",
    WARNING,
    "a padding key has the wrong time or does not repeat its neighbouring real key",
    "Set key 0 to time -1 and the last key to the table's last animation's end + 1, each a copy of its neighbouring real key.",
    also=(INFO,),
    px="noise",
)
_c(
    "MAD_PADDING_MISSING",
    "mad-rule",
    ERROR,
    "a track lacks a padding key (the leading one at -1 s, or the trailing one at the table's last end + 1 s): its first or last segment reads a key outside the array",
    "Export again; a hand-made file needs key 0 at -1 s and a last key at the table's last animation's end + 1 s, each repeating its neighbouring real key.",
)
_c(
    "MAD_STRING",
    "mad",
    ERROR,
    "a name offset is past the string block, or a name has no NUL",
    "A name offset is damaged: export again.",
)
_c(
    "MAD_STRING_BLOCK",
    "mad",
    ERROR,
    "stringBlockLength is negative or larger than the file",
    "The string block length is damaged: export again.",
)
_c(
    "MAD_STRING_BLOCK_OFFSET",
    "mad",
    WARNING,
    "the header's stringBlock offset + stringBlockLength is not the end of the file; the game ignores the "
    "field and takes the last stringBlockLength bytes as the strings. An error when the offset is plausible "
    "and the block runs past the end: the file is cut short (a failed copy) and the names read are wrong",
    "Cut short: copy or export the file again. Otherwise: write the string block last and make the header "
    "offset point at it.",
    also=(ERROR,),
)
_c(
    "MAD_TCB_RANGE",
    "mad-rule",
    WARNING,
    "a key's tension, continuity or bias is outside -1..+1",
    "Keep tension, continuity and bias between -1 and +1.",
)
_c(
    "MAD_TRACK_NAME_DUP",
    "mad-rule",
    WARNING,
    "two tracks have the same name: only the first binds",
    "Merge the two tracks or delete the second.",
)
_c(
    "MAD_TRACK_UNUSED",
    "mad-rule",
    INFO,
    "a track takes part in no animation",
    "Add the track to an animation, or delete it.",
)
_c(
    "MAD_TRUNCATED",
    "mad",
    ERROR,
    "the .mad is shorter than its 40-byte header: the game aborts or reads garbage",
    "The file is cut short: export or copy it again.",
)
_c(
    "MAD_VERSION",
    "mad",
    ERROR,
    "the .mad version is not 0.91",
    "Export with a tool that writes version 0.91.",
)
_c(
    "MAD_WINDOW_GAP",
    "mad-rule",
    INFO,
    "two animation windows are closer than one frame (no stationary frame between them)",
    "Usually nothing (a shared key plays fine); leave one frame between animations to be safe.",
)
_c(
    "MAD_WINDOW_OVERLAP",
    "mad-rule",
    WARNING,
    "two animation windows overlap on the timeline: no stationary frame between them",
    "Move the animations apart on the timeline, one stationary frame between them.",
)

# ---- geo
_c(
    "GEO_BAD_LINK",
    "geo",
    ERROR,
    "a pMother/pDaughter/pSister link is not 0 or the offset of an object record",
    "Fix the hierarchy links (0, or 68 + 112 x object index): export again.",
)
_c(
    "GEO_BAD_MATRIX",
    "geo",
    ERROR,
    "an object's localMatrix holds NaN or infinity",
    "Give the object a finite local matrix.",
)
_c(
    "GEO_COUNT",
    "geo",
    ERROR,
    "an object's vertex/normal/polygon count is negative or cannot fit in the file",
    "An object's counts are damaged: export again.",
)
_c(
    "GEO_HIERARCHY",
    "geo",
    ERROR,
    "the object hierarchy visits an object twice or forms a cycle",
    "Give every object one parent, without cycles: export again.",
)
_c(
    "GEO_IDENT",
    "geo",
    ERROR,
    "the mesh does not start with 'RMF97ba' (.geo) or 'RMF99ba' (.peo)",
    "This is not a .geo/.peo: export the mesh again.",
)
_c(
    "GEO_INTERNAL",
    "geo",
    ERROR,
    "the mesh could not be read for a reason the reader did not foresee (a madview bug)",
    "Report it to madview with the file.",
)
_c(
    "GEO_LIST_OFFSET",
    "geo",
    ERROR,
    "an object's vertex/normal/polygon list overlaps the header or runs past the file",
    "An object's list offsets are damaged: export again.",
)
_c(
    "GEO_MATERIAL_INDEX",
    "geo",
    ERROR,
    "polygons use a material index past the material list",
    "Give those polygons a material the mesh has.",
)
_c(
    "GEO_MAT_COUNT",
    "geo",
    ERROR,
    "the material counts cannot fit in the file",
    "The material counts are damaged: export again.",
)
_c(
    "GEO_MAT_OFFSET",
    "geo",
    ERROR,
    "the material list overlaps the header or runs past the end of the file",
    "The material list offset is damaged: export again.",
)
_c(
    "GEO_MOTHER_MISMATCH",
    "geo",
    WARNING,
    "an object's pMother disagrees with the daughter/sister links",
    "Make pMother agree with the daughter/sister links (export again).",
)
_c(
    "GEO_NONFINITE_VERTEX",
    "geo",
    WARNING,
    "vertices have a NaN or infinite position",
    "Replace the NaN or infinite vertex positions.",
)
_c(
    "GEO_NORMAL_INDEX",
    "geo",
    WARNING,
    "a face or vertex normal index is out of range (shading is wrong)",
    "Recompute the normals (export again).",
)
_c(
    "GEO_NO_OBJECTS",
    "geo",
    WARNING,
    "nPolygonObjects is 0: the mesh has no objects, so the ship is not drawn at this level",
    "Export the mesh again with its objects.",
)
_c(
    "GEO_NO_NAME",
    "geo",
    ERROR,
    "a mesh object has no name (pName 0): no track can bind to it",
    "Name every object of the mesh.",
)
_c(
    "GEO_OBJ_COUNT",
    "geo",
    ERROR,
    "nPolygonObjects records cannot fit in the file",
    "The object count is damaged: export again.",
)
_c(
    "GEO_STRING",
    "geo",
    ERROR,
    "a name offset in the mesh is outside the file or its name has no NUL",
    "A name offset is damaged: export again.",
)
_c(
    "GEO_TRUNCATED",
    "geo",
    ERROR,
    "the mesh is shorter than its 68-byte header: the game aborts or reads garbage",
    "The mesh is cut short: export or copy it again.",
)
_c(
    "GEO_UNREACHABLE_OBJECT",
    "geo",
    WARNING,
    "objects not reached from object 0 and its sisters: never drawn",
    "Link the objects under object 0 or its sisters, or delete them.",
)
_c(
    "GEO_VERSION",
    "geo",
    ERROR,
    "the mesh version is not 0x402",
    "Export with a tool that writes version 0x402.",
)
_c(
    "GEO_VERTEX_INDEX",
    "geo",
    ERROR,
    "polygons use vertex indices >= nVertices (the renderer skips them)",
    "Remove or fix the polygons that use vertices the object does not have.",
)

# ---- lif
_c(
    "LIF_IDENT",
    "lif",
    ERROR,
    "the texture does not start with 'Willy 7': not a LIF file",
    "This is not a .lif: convert the image again.",
)
_c(
    "LIF_INTERNAL",
    "lif",
    ERROR,
    "the texture could not be read for a reason the reader did not foresee (a madview bug)",
    "Report it to madview with the file.",
)
_c(
    "LIF_LAYOUT",
    "lif",
    INFO,
    "the texture's tables are not in the canonical order, or bytes follow them (warning when tables overlap)",
    "Usually nothing; overlapping tables (warning) mean a damaged file: convert it again.",
    also=(WARNING,),
)
_c(
    "LIF_OFFSET",
    "lif",
    ERROR,
    "the image, palette or a flagged team-effect table runs past the end of the file",
    "A table offset is damaged: convert the image again.",
)
_c(
    "LIF_SIZE",
    "lif",
    ERROR,
    "the texture's width or height is outside 1..16384",
    "Give the texture a width and height between 1 and 16384.",
)
_c(
    "LIF_TEAM_OFFSET",
    "lif",
    WARNING,
    "a team-colour flag is set but its table offset is 0 (info: an unflagged table runs past the file)",
    "Clear the team-colour flag, or write the team-effect table and its offset.",
    also=(INFO,),
)
_c(
    "LIF_TEAM_UNUSED",
    "lif",
    INFO,
    "a team-effect table is present but its flag is unset: the game ignores it",
    "Set the team-colour flag (0x10 base, 0x20 stripe) if the ship should take team colours; else drop the table.",
)
_c(
    "LIF_TRUNCATED",
    "lif",
    ERROR,
    "the texture is shorter than its 48-byte header: the game aborts or reads garbage",
    "The texture is cut short: convert or copy it again.",
)
_c(
    "LIF_VERSION",
    "lif",
    ERROR,
    "the texture version is not 0x104",
    "Convert with a tool that writes version 0x104.",
)

# ---- big
_c(
    "BIG_COMPRESSION_TYPE",
    "big",
    INFO,
    "an entry's compressionType is neither 0 nor 1: the game reads any non-zero type as LZSS (so does madview); some extractors treat it as stored",
    "Rebuild the archive so every entry is type 0 (stored) or 1 (LZSS).",
)
_c(
    "BIG_CRC_COLLISION",
    "big",
    ERROR,
    "the game's lookup (name CRCs only when sorted; length and CRCs when not) cannot tell two entries apart: asked for one, it can read the other",
    "Rename one of the two files (an odd-length name's last character is not in its CRC, so `Note.txt` and `Note.txu` collide).",
    also=(WARNING,),
)
_c(
    "BIG_CRC_MISMATCH",
    "big",
    ERROR,
    "an entry's stored name CRCs are not those of its name (either variant): the game cannot find the file "
    "(the archive reader alone says warning; check replays the game's lookup)",
    "Rebuild the archive with biggie: it computes each name's CRCs.",
    also=(WARNING,),
)
_c(
    "BIG_DUPLICATE_NAME",
    "big",
    WARNING,
    "two entries whose names differ only in letter case or slashes: the game's lookup reads one of them (the finding says which and why), the other is never used",
    "Remove the entry the game does not read, or rename it (names differing only in case or slashes are one name to the game).",
)
_c(
    "BIG_CRC_SDL_ONLY",
    "big",
    WARNING,
    "an entry's name CRCs are HomeworldSDL's variant (odd-length names): Relic's game cannot find the file, HomeworldSDL can",
    "For Relic's game, rebuild with Relic's biggie (its CRC leaves out an odd-length name's last character); or rename those files to even-length names. Nothing if the mod is for HomeworldSDL only.",
)
_c(
    "BIG_NAME_TERMINATOR",
    "big",
    INFO,
    "a stored name is not followed by its 0 byte: the game skips that byte unread",
    "Nothing for the game; rebuild the archive with biggie to be safe with other tools.",
)
_c(
    "BIG_NOT_SORTED",
    "big",
    ERROR,
    "the TOC is flagged sorted but is not in (CRC1, CRC2) order, and the game's binary search misses entries: it cannot find those files (warning when it still finds every entry whose CRCs are right)",
    "Rebuild the archive with biggie (it sorts the TOC by CRC), or clear bit 0 of the flags so the game searches the TOC linearly.",
    also=(WARNING,),
)
_c(
    "BIG_UNREADABLE",
    "big",
    ERROR,
    "the archive cannot be read (bad magic, a short header or TOC, an entry past the end of the file, a bad name length, duplicate names): the game reads garbage or fails on it",
    "Rebuild the archive (biggie); the message names the entry and field that are wrong.",
)
_c(
    "BIG_UNSAFE_NAME",
    "big",
    WARNING,
    "a stored name has '..', is absolute, names a drive or holds ':' or control characters: madview never serves or extracts it, and an extractor may write it outside its folder",
    "Store the file under a plain relative name (`R1\\Ship.shp`: no `..`, drive, `:` or leading `\\`), or drop it from the archive.",
)
_c(
    "MAD_NAME_NOT_PRINTABLE",
    "mad",
    ERROR,
    "an animation or track name holds control bytes (below 0x20, 0x7f..0x9f): the string block is damaged, "
    "or a name offset points into other data",
    "The file is damaged: copy or export it again; names are plain text.",
)
_c(
    "MAD_DATA_OVERLAP",
    "mad",
    ERROR,
    "a track's key arrays overlap the header, the animation table, the track records or the string block: "
    "the file does not agree with its header (cut short, or a damaged offset)",
    "The file is damaged: copy or export it again.",
)

# ---- check: what the game does that surprises modders (PLAYBACK.md §4-5)
_c(
    "CLIP_END_NOT_SHOWN",
    "check",
    INFO,
    "the game's 16 Hz clock never shows the clip's end pose: its duration is not a multiple of 1/16 s, the "
    "clip stops at the last tick before its end, and the pose there differs visibly (1 px or more at a "
    "1000-px framing) from the end pose; the game then shows what follows the clip",
    "Make the clip a multiple of 1/16 s long (at 30 fps: 15, 30, 45 ... frames, e.g. 0.5 s), or let it come "
    "to rest before its last tick.",
    px="report",
)
_c(
    "START_POSE_AT_NONE",
    "check",
    INFO,
    "MadStartInfo starts the ship paused at the start of a clip whose first pose looks closed (it differs "
    "visibly from the rest pose), but the game leaves the kind's status at none (only R1 HeavyDefender, R1 "
    "Probe and R2 HeavyCorvette get closed): from none a close request plays the close clip, which starts on "
    "the rest (open) pose, so the ship jumps open and then closes",
    "Nothing, if that is intended; else start the ship in its rest pose (set the MadStartInfo flags to 0), "
    "or expect the first open request to be the one that plays.",
    px="report",
)

# ---- check: levels of detail as the game plays them (PLAYBACK.md §7)
_c(
    "LOD_PART_STILL",
    "check",
    WARNING,
    "a track that moves an object at LOD 0 binds to no object of a later mesh level (names are exact and "
    "case-sensitive at every level): from the distance that level appears at, the part stands still at its rest pose",
    "Give the level's mesh an object with the track's exact name (the message names the near miss, e.g. a "
    "case or `(n)` difference), or accept that the part does not move at that range.",
)
_c(
    "LOD_SWITCH_UNSET",
    "check",
    WARNING,
    "a level that has a next level does not set its bOnN or bOffN: the game keeps the value the previous .lod "
    "it read left in its one table (0 when none did), so the switch depends on load order",
    "Write both `bOnN` and `bOffN` for every level but the last (squared distance / 0.6; Relic's tuning "
    "writes bOn = 0.9 x bOff).",
)
_c(
    "LOD_NO_HYSTERESIS",
    "check",
    WARNING,
    "bOnN is not below bOffN: no hysteresis, the level flickers between N and N + 1 at the boundary",
    "Make `bOnN` smaller than `bOffN` (Relic's tuning writes bOn = 0.9 x bOff).",
)
_c(
    "LOD_SWITCH_ORDER",
    "check",
    WARNING,
    "switch distances that do not grow level by level: the game steps past a level in one frame, so it is "
    "never shown on the way out (bOff) or on the way in (bOn)",
    "Make `bOff0 < bOff1 < ...` and `bOn0 < bOn1 < ...` over the levels that have a next level.",
)
_c(
    "LOD_NO_WAY_BACK",
    "check",
    WARNING,
    "once the ship drops to a level it does not come back as the camera closes in: the last level's bOff (the "
    "game tests it there too) or a bOn is 0, unset, or below the 10 units the camera comes closest "
    "(CAMERA_MIN_ZOOMOUT_DISTANCE); or the last level's bOff is below the distance the ship should come back at, "
    "so it comes back only nearer",
    "Give the last level `bOffN` 10e20 (Relic's REALlyBig), and every other level a `bOnN` of 0.9 x its `bOffN`.",
)
_c(
    "LOD_HIERARCHY_DIFFERS",
    "check",
    INFO,
    "an animated object hangs under another parent in a later mesh level than at LOD 0: its track moves it "
    "relative to that parent there",
    "Nothing, if meant; else give the level's mesh the same hierarchy as LOD 0 for the animated parts.",
)
_c(
    "SHP_DAMAGED_ONLY",
    "check",
    WARNING,
    "a kind's normal open or close group is empty while its damaged group lists clips: above the damage "
    "threshold (a healthy ship) the game plays nothing",
    "List the clips in the normal group as well (the damaged group is only the variant below the threshold).",
)

# ---- anim: the animation core, while a clip plays (madview pose/render/viewer; check reports the
# file rules behind them as the MAD_*/SHP_* codes named in the text)
_c(
    "ANIM_NO_START_KEY",
    "anim",
    ERROR,
    "a track that takes part has no key at the animation's start time (the game reads past its arrays); "
    "madview evaluates from the nearest earlier key (check: MAD_NO_START_KEY)",
    "Key every object of the animation at exactly its first frame.",
)
_c(
    "ANIM_MISSING_PADDING_KEY",
    "anim",
    ERROR,
    "a segment needs a neighbour key that does not exist (padding keys missing); madview uses the nearest key "
    "(check: MAD_PADDING_MISSING)",
    "Export again with the two padding keys.",
)
_c(
    "ANIM_ZERO_LENGTH_SEGMENT",
    "anim",
    WARNING,
    "two keys share a time: a zero-length segment; madview shows the later key (check: MAD_KEY_ORDER)",
    "Make key times strictly increasing.",
)
_c(
    "ANIM_ZERO_TANGENT_SPAN",
    "anim",
    WARNING,
    "duplicate key times around a segment: that tangent gets zero weight (check: MAD_KEY_ORDER)",
    "Make key times strictly increasing.",
)
_c(
    "ANIM_SPLINE_ENDED",
    "anim",
    INFO,
    "the time is past the track's last real key: the last real key is held",
    "Nothing, usually; give the track keys up to the end of every animation it takes part in.",
)
_c(
    "ANIM_DUPLICATE_TRACK",
    "anim",
    WARNING,
    "two tracks share a name: objects of that name bind to the first (check: MAD_TRACK_NAME_DUP)",
    "Merge the two tracks or delete the second.",
)
_c(
    "ANIM_DUPLICATE_OBJECT_NAME",
    "anim",
    INFO,
    "two mesh objects share a name: each binds by its name, so one track moves both",
    "Give every mesh object its own name.",
)
_c(
    "ANIM_DEGENERATE_CLOCK",
    "anim",
    WARNING,
    "the clock's numbers leave float32's working range: framesPerSecond so small or large that a frame "
    "cannot be stepped, an animation window that is not finite, or times so large that float32 cannot add "
    "the game's 1/16 s tick (the game's clip never advances there); madview's player keeps working and says so",
    "Set framesPerSecond to the authoring rate (usually 30) and keep animation times within a few hours.",
)

# ---- the viewer
_c(
    "VIEWER_CHECK_FAILED",
    "viewer",
    WARNING,
    "the viewer's background check of the ship failed (a madview bug)",
    "Run madview check on the ship from the command line, and report the failure with the files.",
)
