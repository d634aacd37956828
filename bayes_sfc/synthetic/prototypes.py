"""The known truth of the embedded corpus: actors, attitude prototypes, noise.

Every expressive take is the neutral take of the same actor and sentence
transformed by the prototype of its style, scaled by an actor factor, plus
documented noise.  Prototypes are functions of a syllable's position only: with
``i = 1..n`` the syllable index and ``n`` the number of syllables,

* ``x = (i - 1) / (n - 1)`` is the relative position (``x = 0`` when ``n = 1``),
* ``final = 1`` on the last syllable, else 0.

Acoustic prototypes (three numbers each, :class:`Contour`):

``melody``  (semitones, at 20 / 50 / 80 % of the vocalic nucleus)
    ``delta[i, j] = offset + slope * x + final * w_j * [i == n]`` with the
    final-syllable weights ``w = (0.25, 0.625, 1.0)`` (a rise or fall that
    grows through the last nucleus, :data:`FINAL_WEIGHTS`).
``rhythm``  (lengthening coefficient C, SPEC §1)
    ``deltaC[i] = offset + slope * x + final * [i == n]``.
``energy``  (dB over the nucleus)
    ``deltaE[i] = offset + slope * x + final * [i == n]``.

Motion prototypes: per channel an ``offset`` and a ``slope`` (value
``offset + slope * x`` for syllable i, in degrees for head rotations and in
blendshape weight units for the others), added to the neutral motion.

Actor factors multiply every parameter of a group (``melody``, ``rhythm``,
``energy``, ``motion``), and ``blink_interval`` multiplies the mean and sd of
the inter-blink interval.

Noise (per expressive take, :data:`NOISE`): a take offset of the melody
(``melody_take_sd``) plus independent noise at every melody point
(``melody_point_sd``); independent noise on every deltaC (``rhythm_sd``) and
every energy delta (``energy_sd``); a take offset on every motion channel of the
style's prototype (``motion_head_sd`` degrees for head rotations,
``motion_blendshape_sd`` for blendshapes).  Neutral takes get no noise: they
are eSpeak's output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# the blink prototype is synthesis's (the generator blinks the way convert does); re-exported
from ..features.acoustic import POINTS
from ..synthesis.blinks import BLINK_CLOSING, BLINK_DURATION, blink_shape

__all__ = [
    "Contour", "Actor", "StylePrototype", "ACTORS", "STYLES", "STYLE_NAMES", "NEUTRAL", "NOISE",
    "FINAL_WEIGHTS", "NUCLEUS_POINTS", "HEAD_CHANNELS", "UPPER_CHANNELS", "LOWER_CHANNELS",
    "MOTION_CHANNELS", "BLINK_DURATION", "BLINK_CLOSING", "BLINK_MIN_INTERVAL", "blink_shape",
    "positions", "acoustic_prototype", "motion_prototype", "VOICE_TILTS", "VOICE_FACTORS", "VOICE_TILT_TAKE_SD",
    "voice_tilt_prototype",
]

#: Where the melody is stylised inside each vocalic nucleus (fractions of its duration).
#: Where the prototypes' contours are read: the feature extraction's points (the old name kept).
NUCLEUS_POINTS = POINTS
#: How a melody ``final`` rise/fall is spread over the last nucleus's three points.
FINAL_WEIGHTS = (0.25, 0.625, 1.0)

NEUTRAL = "neutral"

#: Head rotations, degrees (pitch > 0: head down; yaw > 0: turned to the actor's left;
#: roll > 0: tilted towards the actor's left shoulder).
HEAD_CHANNELS = ("headPitch", "headYaw", "headRoll")
#: The 19 upper-face ARKit blendshapes (eyes and brows), weights in [0, 1].
UPPER_CHANNELS = (
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "eyeBlinkLeft", "eyeBlinkRight", "eyeLookDownLeft", "eyeLookDownRight", "eyeLookInLeft",
    "eyeLookInRight", "eyeLookOutLeft", "eyeLookOutRight", "eyeLookUpLeft", "eyeLookUpRight",
    "eyeSquintLeft", "eyeSquintRight", "eyeWideLeft", "eyeWideRight",
)
#: 29 lower-face ARKit blendshapes (jaw, mouth, cheeks, nose), weights in [0, 1].
LOWER_CHANNELS = (
    "jawOpen", "jawForward", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft",
    "mouthStretchLeft", "mouthStretchRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight", "mouthRollLower", "mouthRollUpper",
    "mouthPressLeft", "mouthPressRight", "mouthShrugLower", "mouthShrugUpper",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "cheekSquintLeft", "cheekSquintRight", "cheekPuff",
    "noseSneerLeft", "noseSneerRight",
)
MOTION_CHANNELS = HEAD_CHANNELS + UPPER_CHANNELS + LOWER_CHANNELS

#: Inter-blink intervals are drawn from a Gaussian truncated to values above this (s).
BLINK_MIN_INTERVAL = 0.3


@dataclass(frozen=True, slots=True)
class Contour:
    """``offset + slope * x + final * [last syllable]`` (see the module docstring)."""

    offset: float = 0.0
    slope: float = 0.0
    final: float = 0.0

    def scaled(self, f: float) -> "Contour":
        return Contour(self.offset * f, self.slope * f, self.final * f)

    def as_dict(self) -> dict:
        return {"offset": self.offset, "slope": self.slope, "final": self.final}


@dataclass(frozen=True, slots=True)
class Actor:
    """A synthetic actor: a Praat eSpeak voice and the factors scaling every prototype."""

    name: str
    voice: str
    description: str
    factors: dict = field(default_factory=dict)


ACTORS: dict[str, Actor] = {
    "male1": Actor("male1", "Male1", "eSpeak French male voice (register about 90 Hz); "
                   "reference actor, every factor 1",
                   {"melody": 1.0, "rhythm": 1.0, "energy": 1.0, "motion": 1.0, "blink_interval": 1.0}),
    "female1": Actor("female1", "Female1", "eSpeak French female voice (register about 170 Hz); "
                     "wider melody and face, less rhythmic variation, blinks a little more often",
                     {"melody": 1.25, "rhythm": 0.8, "energy": 0.9, "motion": 1.2, "blink_interval": 0.9}),
}


@dataclass(frozen=True, slots=True)
class StylePrototype:
    """The attitude prototype of one style (before actor scaling)."""

    name: str
    description: str
    melody: Contour = Contour()
    rhythm: Contour = Contour()
    energy: Contour = Contour()
    #: channel -> (offset, slope)
    motion: dict = field(default_factory=dict)
    #: (mean, sd) of the inter-blink interval in seconds
    blinks: tuple = (3.0, 1.0)

    def as_dict(self) -> dict:
        return {
            "description": self.description,
            "melody": self.melody.as_dict(), "rhythm": self.rhythm.as_dict(),
            "energy": self.energy.as_dict(),
            "motion": {ch: {"offset": o, "slope": s} for ch, (o, s) in sorted(self.motion.items())},
            "blinks": {"mean_interval": self.blinks[0], "sd_interval": self.blinks[1]},
        }


def _both(name: str, offset: float, slope: float = 0.0) -> dict:
    return {name + "Left": (offset, slope), name + "Right": (offset, slope)}


STYLES: dict[str, StylePrototype] = {s.name: s for s in (
    StylePrototype(
        NEUTRAL, "eSpeak's own rendering, untouched (the reference of every delta)",
        blinks=(3.0, 1.0)),
    StylePrototype(
        "comforting", "making someone feel less worried: low, gently falling melody, slow and soft, "
        "warm smile, head tilted and slightly lowered, inner brows raised",
        melody=Contour(-1.5, -1.0, -2.0), rhythm=Contour(0.20, 0.10, 0.30),
        energy=Contour(-4.0, -1.0, -1.0),
        motion={"headPitch": (2.0, 1.0), "headRoll": (3.0, 0.0), "browInnerUp": (0.15, 0.0),
                **_both("mouthSmile", 0.20, 0.05), **_both("cheekSquint", 0.08), **_both("eyeSquint", 0.08),
                **_both("eyeLookDown", 0.08)},
        blinks=(3.6, 1.2)),
    StylePrototype(
        "doubtful", "unwilling to believe: question-like final rise and final lengthening, "
        "lowered energy towards the end, head turned away, one brow raised, lips pressed",
        melody=Contour(1.0, 0.5, 4.0), rhythm=Contour(0.10, 0.20, 0.60),
        energy=Contour(-2.0, -1.5, 0.0),
        motion={"headYaw": (4.0, 2.0), "headRoll": (-2.0, 0.0), "headPitch": (-1.0, 0.0),
                "browOuterUpLeft": (0.30, 0.0), "browDownRight": (0.15, 0.0),
                **_both("mouthPress", 0.15), **_both("mouthFrown", 0.10),
                "eyeLookOutRight": (0.15, 0.0), "eyeLookInLeft": (0.15, 0.0)},
        blinks=(2.4, 0.8)),
    StylePrototype(
        "ironic", "meaning the opposite: high start and wide declination, exaggerated final rise, "
        "lengthened syllables, one-sided smile, chin up, eyes rolled up",
        melody=Contour(2.0, -3.0, 2.5), rhythm=Contour(0.25, 0.0, 0.40),
        energy=Contour(1.0, -2.0, 1.0),
        motion={"headPitch": (-2.0, 0.0), "headYaw": (-3.0, 0.0), "headRoll": (2.0, 0.0),
                "mouthSmileLeft": (0.30, 0.0), "mouthSmileRight": (0.08, 0.0), "mouthLeft": (0.10, 0.0),
                "mouthDimpleLeft": (0.15, 0.0), "browOuterUpRight": (0.20, 0.0),
                **_both("eyeSquint", 0.12), **_both("eyeLookUp", 0.12)},
        blinks=(2.6, 0.9)),
    StylePrototype(
        "scandalized", "shocked by improper behaviour: very high, loud, fast start with a long "
        "final syllable, head thrown back, brows raised, eyes wide, mouth open",
        melody=Contour(5.0, -2.0, 1.5), rhythm=Contour(-0.10, 0.10, 0.50),
        energy=Contour(5.0, -1.0, 1.0),
        motion={"headPitch": (-3.0, -2.0), "browInnerUp": (0.40, 0.0), **_both("browOuterUp", 0.35),
                **_both("eyeWide", 0.40), "jawOpen": (0.08, 0.0), **_both("mouthFrown", 0.15),
                **_both("noseSneer", 0.12), **_both("mouthStretch", 0.12)},
        blinks=(1.8, 0.6)),
    StylePrototype(
        "confronted", "approached in a threatening way: low, falling, clipped and loud, "
        "head lowered, brows down, eyes narrowed and looking up from under the brows, jaw forward",
        melody=Contour(-0.5, 1.0, -3.0), rhythm=Contour(-0.15, 0.0, 0.20),
        energy=Contour(3.0, 1.0, 1.0),
        motion={"headPitch": (3.0, 0.0), **_both("browDown", 0.35), **_both("eyeSquint", 0.25),
                **_both("mouthPress", 0.25), "jawForward": (0.15, 0.0), **_both("eyeLookUp", 0.15)},
        blinks=(4.2, 1.4)),
    StylePrototype(
        "seductive", "physically attractive: low, breathy and slow, soft energy, smile, "
        "head tilted, heavy eyelids, gaze down",
        melody=Contour(-2.5, -0.5, -1.0), rhythm=Contour(0.35, 0.10, 0.50),
        energy=Contour(-5.0, 0.0, -1.0),
        motion={"headRoll": (4.0, 0.0), "headPitch": (2.0, 0.0), "headYaw": (-2.0, 0.0),
                **_both("mouthSmile", 0.25), **_both("eyeSquint", 0.15), **_both("eyeBlink", 0.15),
                "browOuterUpLeft": (0.08, 0.0), **_both("eyeLookDown", 0.12), "mouthPucker": (0.05, 0.0)},
        blinks=(2.8, 1.0)),
)}

STYLE_NAMES: tuple[str, ...] = tuple(STYLES)

#: Voice-quality prototypes (issue 11), used only by a corpus generated with ``voice_quality=True``
#: (:func:`bayes_sfc.synthetic.generate.generate_corpus`; the default corpus keeps eSpeak's spectrum): a
#: spectral tilt in dB/octave about 1 kHz per style, applied to the whole expressive take
#: (:func:`bayes_sfc.synthesis.voice.tilt_filter`; > 0 brighter and tenser, < 0 darker and softer), times the
#: actor's :data:`VOICE_FACTORS`, plus a take offset of sd :data:`VOICE_TILT_TAKE_SD`.
VOICE_TILTS = {NEUTRAL: 0.0, "comforting": -1.5, "doubtful": -0.5, "ironic": 0.5, "scandalized": 2.5,
               "confronted": 2.0, "seductive": -2.5}
#: actor factor of the tilt prototypes
VOICE_FACTORS = {"male1": 1.0, "female1": 0.8}
#: dB/octave, one tilt offset per expressive take
VOICE_TILT_TAKE_SD = 0.3


def voice_tilt_prototype(style: str, actor: str) -> float:
    """The noise-free spectral tilt (dB/octave) of a take of ``style`` by ``actor`` (:data:`VOICE_TILTS`)."""
    return VOICE_TILTS[style] * VOICE_FACTORS[actor]


#: Documented noise scales of expressive takes (see the module docstring).
NOISE = {
    "melody_take_sd": 0.3,      # semitones, one offset per take
    "melody_point_sd": 0.3,     # semitones, per nucleus point
    "rhythm_sd": 0.03,          # lengthening coefficient, per syllable
    "energy_sd": 0.5,           # dB, per syllable
    "motion_head_sd": 0.5,      # degrees, one offset per take and head channel
    "motion_blendshape_sd": 0.02,  # weight units, one offset per take and blendshape channel
}


def positions(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(x, final)`` for ``n`` syllables: relative position and last-syllable indicator."""
    i = np.arange(n, dtype=float)
    x = i / (n - 1) if n > 1 else np.zeros(n)
    final = np.zeros(n)
    final[-1] = 1.0
    return x, final


def acoustic_prototype(style: str, actor: str, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Noise-free deltas for a sentence of ``n`` syllables.

    Returns
    -------
    f0 : (n, 3) semitones at the 20/50/80 % nucleus points
    dC : (n,) lengthening-coefficient deltas
    dE : (n,) energy deltas in dB
    """
    p = STYLES[style]
    fa = ACTORS[actor].factors
    x, fin = positions(n)
    m = p.melody.scaled(fa["melody"])
    f0 = (m.offset + m.slope * x)[:, None] + m.final * fin[:, None] * np.asarray(FINAL_WEIGHTS)[None, :]
    r = p.rhythm.scaled(fa["rhythm"])
    e = p.energy.scaled(fa["energy"])
    return f0, r.offset + r.slope * x + r.final * fin, e.offset + e.slope * x + e.final * fin


def motion_prototype(style: str, actor: str, n: int) -> dict[str, np.ndarray]:
    """Noise-free per-syllable motion deltas ``{channel: (n,)}`` (only the style's channels)."""
    p = STYLES[style]
    f = ACTORS[actor].factors["motion"]
    x, _ = positions(n)
    return {ch: f * (o + s * x) for ch, (o, s) in sorted(p.motion.items())}
