"""The rule decomposer's first half: normalise an instruction, split it into clauses, tag their words.

Tags are the vocabulary's ``KIND:value`` tokens (:mod:`rivervln.language.vocabulary`), longest phrase
first. Three readings need the neighbouring words:
- the boat itself ("steer the boat", "bring the vessel to a halt") is ``ego``, not a moored boat,
  unless a colour or "moored"/"tied"... comes before it or a landmark preposition governs it;
- an ordinal counts only when a landmark follows it ("the second bridge", not "first, go ...");
- "right" before a relation or adverb ("stop right next to it") is an intensifier, not a side.
Words outside the vocabulary are kept in ``Clause.unknown``: the reader ignores the plain ones (the
letters a–z and apostrophes, accents stripped), or refuses the ones that name a landmark, a colour or an
action it cannot place, a symbol, emoji or number it does not read, and any word that is not plain ("rеd"
with a Cyrillic "е", "r̶e̶d̶", a control character: ``Clause.unplaceable``; :func:`could_mean`,
:mod:`rivervln.language.characters`).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field

from rivervln.language.characters import glued, oddity, plain, symbol
from rivervln.language.refusal import check_instruction
from rivervln.language.vocabulary import (
    BANK_WORDS,
    BEFORE_PHRASES,
    CATEGORY_PHRASES,
    COLORS,
    COMPOUND_CUES,
    CONNECTIVES,
    EGO_BREAKERS,
    EGO_NOUNS,
    FILLER,
    FOREIGN_ACTIONS,
    FOREIGN_COLORS,
    FORK_WORDS,
    INTERJECTION_RIGHT,
    LANDMARK_PREPOSITIONS,
    NEAR_AS_NEAR,
    NEAR_PHRASES,
    NUMBERS,
    ONE_WORDS,
    ORDINALS,
    PASS_CUES,
    PASSBY_CUES,
    PRONOUNS,
    SCENERY,
    SEEK_CUES,
    SIDE_PHRASES,
    STOP_CUES,
    TURN_CUES,
    VAGUE_NUMBERS,
)

ORDINAL_WORDS = {n: w for w, n in ORDINALS.items() if w.isalpha()}  # 2 -> "second" ("bridge 2")
OPENING_WORDS = set(CATEGORY_PHRASES["bridge_opening"]) | {"arched", "opening", "span", "spanned"}
DETERMINERS = frozenset({"the", "a", "an", "this", "that", "your", "our", "my", "its"})
SPELLINGS = {"thru": "through", "n": "and", "&": "and", "+": "and", "@": "at", "nr": "near", "b4": "before", "u": "you",
             "ur": "your", "w": "with", "w/": "with", "pls": "please", "plz": "please", "till": "until", "til": "until"}

ROMAN = re.compile(r"(?=[ivx]{2,}$)x{0,3}(?:ix|iv|v?i{0,3})")  # "ii" to "xxxix": an ordinal in another spelling


def _phrase_table() -> list[tuple[list[str], list[str]]]:
    table: list[tuple[list[str], list[str]]] = []

    def add(phrase: str, tokens: str) -> None:
        table.append((phrase.split(), tokens.split()))

    for cat, phrases in CATEGORY_PHRASES.items():
        for ph in phrases:
            add(ph, f"cat:{cat}")
    for c in COLORS:
        add(c, f"color:{c}")
    for side, phrases in SIDE_PHRASES.items():
        for ph in phrases:
            add(ph, f"side:{side}")
    for word, n in ORDINALS.items():
        add(word, f"ord:{n}")
    for ph in BEFORE_PHRASES:
        add(ph, "rel:before")
    for ph in NEAR_PHRASES:
        add(ph, "rel:near" if ph in NEAR_AS_NEAR else "rel:beside")
    for ph, tokens in COMPOUND_CUES.items():
        add(ph, tokens)
    for phrases, token in ((STOP_CUES, "act:stop"), (PASSBY_CUES, "act:passby"), (TURN_CUES, "act:turn"),
                           (FORK_WORDS, "fork"), (BANK_WORDS, "bank"), (PASS_CUES, "act:pass"),
                           (PRONOUNS, "ref:it"), (ONE_WORDS, "ref:one"), (SEEK_CUES, "act:seek")):
        for ph in phrases:  # in this order: a phrase in two lists takes the first one's token
            add(ph, token)
    table.sort(key=lambda e: -len(e[0]))  # longest first; ties keep the order above
    return table


PHRASES = _phrase_table()
_FIRST_WORDS: dict[str, list] = {}
for _phrase, _tokens in PHRASES:
    _FIRST_WORDS.setdefault(_phrase[0], []).append((_phrase, _tokens))
# words a misspelling may be corrected to: those that name a landmark, colour, side, order or action
CONTENT_WORDS = frozenset(w for p, _ in PHRASES for w in p if len(w) >= 4) - FILLER


@dataclass
class Clause:
    text: str
    tokens: list[str] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)
    unplaceable: list[str] = field(default_factory=list)  # words naming what no stage can hold
    opens_with: str = ""  # "before" / "after" when the clause is subordinate ("before you turn ...")
    spans: list[tuple[int, int]] = field(default_factory=list)  # each token's words: text.split()[a:b]

    def add(self, tokens: list[str], start: int, end: int) -> None:
        self.tokens.extend(tokens)
        self.spans.extend([(start, end)] * len(tokens))

    def side_after(self, k: int, leads: tuple[str, ...]) -> bool:
        """Token ``k`` follows one of the phrases ``leads``, with "its" or "the" between or not ("on its
        left side", "using the middle one")."""
        words = self.text.split()
        a = self.spans[k][0]
        ends = (a, a - 1) if a and words[a - 1] in ("its", "the", "her") else (a,)
        return any(words[max(0, e - len(lead.split())):e] == lead.split() for e in ends for lead in leads)

    def words_of(self, k: int) -> str:
        """The words token ``k`` was read from ("left-hand" for ``side:left``), as the clause spells them."""
        a, b = self.spans[k]
        return " ".join(self.text.split()[a:b])

    def has(self, prefix: str) -> bool:
        return any(t.startswith(prefix) for t in self.tokens)

    def values(self, kind: str) -> list[str]:
        return [t.split(":", 1)[1] for t in self.tokens if t.startswith(kind + ":")]


def names_a_number(word: str) -> bool:
    """``word`` holds a digit ("5th", "20m", "bridge 7") or a symbol ("🌉", "→"), or is a Roman numeral
    ("bridge iii")."""
    return any(ch.isdigit() or symbol(ch) for ch in word) or ROMAN.fullmatch(word) is not None


def could_mean(word: str) -> bool:
    """A word outside the vocabulary that may carry what a stage needs: a number, symbol or Roman numeral
    (:func:`names_a_number`), or a word that is not made of the letters a–z and apostrophes
    (:func:`~rivervln.language.characters.oddity`: "rеd" with a Cyrillic "е", "r̶e̶d̶", "re\u200bd", a
    control character, "красный"). The reader refuses it rather than drop it: only "1" to "4" (a count,
    "bridge 2"), "1st" to "4th" and the symbols it reads ("&", "+", "@") are words of its vocabulary;
    the words it ignores are plain ones (a–z and apostrophes, accents stripped)."""
    return names_a_number(word) or bool(oddity(word))


def normalise(text: str) -> str:
    t = plain(check_instruction(text)).lower()
    t = re.sub(r"\bthere(?:'s| is| are|'ll be| will be| should be|'re)\b", " ", t)  # not the pronoun "there"
    t = re.sub(r"(\w)'s\b", r"\1", t)  # the bridge's left arch -> the bridge left arch
    t = re.sub(r"(\w)'(ll|re|ve|d|m)\b", r"\1", t)  # you'll, we're, you've, i'd
    t = re.sub(r"n't\b", " not", t)
    t = re.sub(r"\bmore than (one|two|three)\b|\bnot the \w+ one\b|\bnot the \w+ \w+\b(?= ?[,.;])", " ", t)
    t = re.sub(r"\b(?:right )?(?:ahead of|in front of) (?:you|us|me)\b", "ahead", t)  # where one looks: no relation
    t = re.sub(r"[-/]", " ", t)
    t = re.sub(r"[()\[\]]", " , ", t)  # an aside in brackets is a clause of its own; quotes are not
    t = t.replace('"', " ")
    t = re.sub(r"[—–]", " ; ", t)
    t = re.sub(r"\s+", " ", t).strip()
    t = re.sub(r"(^|[.!?] )(right|ok|okay|alright|so)\s*,\s*", r"\1", t)  # "Right, so ...": no side
    t = re.sub(r"(^|[.!?] )(right|ok|okay|alright) (?=so\b)", r"\1", t)  # "Right so you go ...": no side
    t = re.sub(r"\bbridge (?:number |no\.? |# ?)?([1-4])\b", lambda m: f"{ORDINAL_WORDS[int(m.group(1))]} bridge", t)
    t = " ".join(SPELLINGS.get(w, w) for w in t.split(" "))
    src = t  # letters a-z glued to other letters are no slip to correct: the whole word is refused
    t = re.sub(r"[a-z]+", lambda m: m.group() if glued(src, m.start(), m.end()) else corrected(m.group()), t)
    return INTERJECTION_RIGHT.sub("", t)


def _edits(w: str) -> set[str]:
    """Words one typing slip away: a swap of neighbours (any length >= 4), or for words of 5+ letters
    one letter dropped, added or changed."""
    out = {w[:i] + w[i + 1] + w[i] + w[i + 2:] for i in range(len(w) - 1)} if len(w) >= 4 else set()
    if len(w) >= 5:
        letters = "abcdefghijklmnopqrstuvwxyz"
        out |= {w[:i] + w[i + 1:] for i in range(len(w))}
        out |= {w[:i] + c + w[i:] for i in range(len(w) + 1) for c in letters}
        out |= {w[:i] + c + w[i + 1:] for i in range(len(w)) for c in letters}
    return out - {w}


@functools.lru_cache(maxsize=4096)
def corrected(w: str) -> str:
    """``w``, or the one content word of the vocabulary it is a typing slip of ("brige", "yelow", "bouy")."""
    if not w.isalpha() or w in _FIRST_WORDS or w in FILLER or w in SCENERY or w in NUMBERS or not 4 <= len(w) <= 20:
        return w
    hits = sorted(_edits(w) & CONTENT_WORDS - {w[:-1]})  # "hangs" is an inflection of "hang", not a slip
    if len(hits) > 1:  # a slip rarely hits the first letter
        hits = [h for h in hits if h[0] == w[0]]
    return hits[0] if len(hits) == 1 else w


def split_clauses(text: str) -> list[str]:
    t = " " + normalise(text) + " "
    t = re.sub(r"[.;:!?,]", " | ", t)
    t = re.sub(r" (?:but|and) (?=(?:not|never|dont) )| (?:rather than|instead of) ", lambda m: " | " if
               m.group().strip() in ("but", "and") else " | not ", t)  # "under the bridge but not its left arch"
    for c in CONNECTIVES:
        t = t.replace(c, " | ")
    return [c.strip() for c in t.split("|") if c.strip()]


def _is_ego(words: list[str], i: int) -> bool:
    before = words[max(0, i - 3):i]
    if any(w in EGO_BREAKERS or w in COLORS for w in before[-2:]):
        return False
    j = i - 1
    while j >= 0 and words[j] in DETERMINERS:
        j -= 1
    if j >= 0 and (words[j] in LANDMARK_PREPOSITIONS or words[j] in {"to", "of", "from"}):
        return False
    return True


def tag(clause: str) -> Clause:
    words = clause.split()
    out = Clause(clause)
    if words and words[0] in ("before", "after") and len(words) > 1 and words[1] not in ("that", "this", "it"):
        out.opens_with = words[0]
    i = 0
    while i < len(words):
        w = words[i]
        if w in EGO_NOUNS and _is_ego(words, i):
            out.add(["ego"], i, i + 1)
            i += 1
            continue
        # counts: "three arched bridge", "two opening bridge", "bridge with three openings", "3 span"
        if w in NUMBERS and i + 1 < len(words) and words[i + 1] in OPENING_WORDS:
            out.add([f"count:{NUMBERS[w]}"], i, i + 2)
            i += 2
            continue
        if w in VAGUE_NUMBERS and i + 1 < len(words) and words[i + 1] in OPENING_WORDS:
            i += 2  # "with several openings": what the bridge looks like, not a count nor an opening to take
            continue
        for phrase, tokens in _FIRST_WORDS.get(w, ()):
            if words[i:i + len(phrase)] == phrase:
                if tokens[0].startswith("ord:") and not _landmark_follows(words, i + len(phrase)):
                    continue
                out.add(tokens, i, i + len(phrase))
                i += len(phrase)
                break
        else:
            if w not in FILLER:
                out.unknown.append(w)
                if w in FOREIGN_COLORS or w in FOREIGN_ACTIONS or could_mean(w):
                    out.unplaceable.append(w)
            i += 1
    out.unplaceable += [w for w in _unplaced_nouns(words) if not could_mean(w)]  # those are listed already
    if out.opens_with == "before" and out.tokens[:1] == ["rel:before"] and any(
            t in ("act:stop", "act:turn", "act:pass", "act:passby") for t in out.tokens):
        del out.tokens[0], out.spans[0]  # "before you stop beside the dock": a conjunction, not the stop's relation
    return out


def _landmark_follows(words: list[str], j: int) -> bool:
    """A landmark noun right after an ordinal, past colours, counts and size words ("second red bridge")."""
    while j < len(words) and (words[j] in COLORS or words[j] in NUMBERS.keys() - {"one"}  # "the second one"
                              or words[j] in OPENING_WORDS - {"opening"}
                              or words[j] in ("big", "small", "large", "tall", "little", "low", "high")):
        j += 1
    if j >= len(words) or words[j] in EGO_NOUNS:
        return False
    return any(t[0].startswith("cat:") or t[0] == "ref:one" for _, t in _FIRST_WORDS.get(words[j], ()))


def _known(w: str) -> bool:
    return w in _FIRST_WORDS or w in NUMBERS


def _unplaced_nouns(words: list[str]) -> list[str]:
    """Head nouns of noun phrases after a landmark preposition that name no landmark ("beside the submarine")."""
    out = []
    for i, w in enumerate(words[:-1]):
        if w not in LANDMARK_PREPOSITIONS or words[i + 1] not in DETERMINERS:
            continue
        j, head = i + 2, None
        while j < len(words) and not _known(words[j]) and words[j] not in FILLER:
            head = words[j]
            j += 1
        phrase_goes_on = j < len(words) and words[j] not in FILLER and words[j] not in LANDMARK_PREPOSITIONS
        if head is not None and head not in SCENERY and not phrase_goes_on and head not in EGO_NOUNS:
            out.append(head)
    return out


def mentions(text: str) -> tuple[set[str], set[str]]:
    """The landmark categories and colours ``text`` names, as the tagger reads them (the boat itself is
    not a landmark); unplaceable words are skipped."""
    clauses = [tag(c) for c in split_clauses(text)]
    return ({v for c in clauses for v in c.values("cat")}, {v for c in clauses for v in c.values("color")})
