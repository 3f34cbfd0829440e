"""Register words for sweeps of the map's write rule: what the bank, the C header and Register.accepts must agree on.

Three kinds, so every branch of the rule is reached: any 32-bit word (mostly refused: bits outside the fields),
words made of in-width field values (refused where a value is above its field's limit) and words made of
in-limit values of the writable fields (accepted unless an enum value names no member).
"""

from __future__ import annotations

import random

from plazer.regmap import Register


def sample_words(reg: Register, rng: random.Random, n: int) -> list[int]:
    words = []
    for _ in range(n):
        kind = rng.randrange(3)
        if kind == 0:
            v = rng.getrandbits(32)
        elif kind == 1:
            v = sum(rng.randint(0, f.max) << f.lsb for f in reg.fields)
        else:
            v = sum(rng.randint(0, f.limit) << f.lsb for f in reg.fields if f.writable)
        words.append(v)
    return words
