"""Words and templates of the instruction grammar: one lexicon for Train/Val, a disjoint one reserved
for Test-Unseen (held-out phrasing). Templates use {placeholders} filled by ``instructions.py``."""

from __future__ import annotations

from dataclasses import dataclass

from rivervln.tasks import splits


@dataclass(frozen=True)
class Lexicon:
    name: str
    side: dict  # side -> words
    opening: tuple
    gate: tuple
    sign: tuple
    direction: dict  # left/right -> words for a turn
    category: dict  # landmark category -> words
    pass_opening: tuple
    pass_bridge: tuple
    pass_gate: tuple
    after_pass: tuple  # subordinate clauses: "after passing {what}"
    turn: tuple
    stop: tuple
    stop_before: tuple
    stop_near: tuple
    until_near: tuple  # "continue until you see {what}, then stop beside it"
    connectives: tuple
    ordinals: tuple = ("first", "second", "third", "fourth")
    counts: tuple = ("", "one", "two", "three", "four")


TRAIN = Lexicon(
    name=splits.TRAIN,
    side={"left": ("left", "port", "left-hand", "leftmost"), "right": ("right", "starboard", "right-hand", "rightmost"),
          "middle": ("middle", "central", "centre")},
    opening=("opening", "arch", "span", "gap"),
    gate=("gate", "light gate", "lit gate"),
    sign=("sign", "direction sign", "signpost", "arrow sign"),
    direction={"left": ("left", "the left branch", "the port branch"),
               "right": ("right", "the right branch", "the starboard branch")},
    category={"building": ("building", "block"), "house": ("house", "cottage"), "tower": ("tower",),
              "crane": ("crane",), "lighthouse": ("lighthouse",), "dock": ("dock", "jetty", "pier", "wharf"),
              "moored_boat": ("moored boat", "boat"), "buoy": ("buoy", "marker buoy"), "bridge": ("bridge",),
              "light_gate": ("gate", "light gate")},
    pass_opening=("pass through the {side} {opening} of {bridge}", "go under {bridge} through its {side} {opening}",
                  "take the {side} {opening} under {bridge}", "steer through the {side} {opening} of {bridge}"),
    pass_bridge=("pass under {bridge}", "go beneath {bridge}", "continue under {bridge}", "head under {bridge}"),
    pass_gate=("pass through {gate}", "go through {gate}", "steer between the posts of {gate}"),
    after_pass=("after passing {what}", "once you are through {what}", "after going through {what}"),
    turn=("at the {sign}, take {dir_branch}", "when you reach the {sign}, bear {dir}", "turn {dir} at the {sign}",
          "keep {dir} at the fork with the {sign}"),
    stop=("stop", "come to a stop", "halt", "bring the boat to rest"),
    stop_before=("stop before {target}", "halt short of {target}", "come to rest just before {target}",
                 "stop before reaching {target}"),
    stop_near=("stop beside {target}", "pull up next to {target}", "stop near {target}", "come to rest by {target}"),
    until_near=("continue until you see {target}, then stop beside it",),
    connectives=(", then ", " and then ", ". Then ", ". After that, ", ", and "),
)

TEST_UNSEEN = Lexicon(
    name=splits.TEST_UNSEEN,
    side={"left": ("left-side", "port-side", "far-left"), "right": ("right-side", "starboard-side", "far-right"),
          "middle": ("center", "centermost")},
    opening=("passage", "archway", "bay"),
    gate=("gateway", "pair of lit posts", "beacon gate"),
    sign=("signboard", "marker board", "arrow board"),
    direction={"left": ("left", "the left-hand channel", "the port-side channel"),
               "right": ("right", "the right-hand channel", "the starboard-side channel")},
    category={"building": ("office block", "large building"), "house": ("home", "small house"),
              "tower": ("tall tower",), "crane": ("harbour crane", "cargo crane"), "lighthouse": ("light tower",),
              "dock": ("landing stage", "quay"), "moored_boat": ("tied-up boat", "moored vessel"),
              "buoy": ("floating marker",), "bridge": ("bridge",), "light_gate": ("gateway",)},
    pass_opening=("make your way through the {side} {opening} beneath {bridge}",
                  "cruise under {bridge} using its {side} {opening}", "aim for the {side} {opening} of {bridge}"),
    pass_bridge=("cruise beneath {bridge}", "make your way under {bridge}", "slip under {bridge}"),
    pass_gate=("thread through {gate}", "cruise between {gate}"),
    after_pass=("having cleared {what}", "as soon as you have passed {what}"),
    turn=("veer {dir} where the river splits at the {sign}", "at the {sign}, follow {dir_branch}",
          "choose {dir_branch} by the {sign}"),
    stop=("hold position", "wait there", "bring her to a halt"),
    stop_before=("wait just short of {target}", "hold position before {target}"),
    stop_near=("moor alongside {target}", "draw up by {target}", "wait next to {target}"),
    until_near=("keep going until {target} comes into view and wait next to it",),
    connectives=(". Next, ", "; afterwards ", ", followed by this: ", ". Finally, "),
)

LEXICONS = {lex.name: lex for lex in (TRAIN, TEST_UNSEEN)}  # named after the splits they serve
