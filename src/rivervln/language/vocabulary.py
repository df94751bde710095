"""The rule decomposer's vocabulary: phrases mapped to canonical tokens, and the words it may ignore.

Longer phrases win (``"light gate"`` before ``"light"``). A canonical token is ``KIND:value``:
``cat:`` a category, ``color:``, ``side:``, ``dir:`` (a turn's direction word), ``ord:``, ``count:``,
``act:`` an action cue (pass, turn, stop, seek, passby), ``rel:`` a stopping relation, ``ref:it`` a
pronoun, ``ref:one`` "the one" (the last named kind again), ``fork`` a word for the river's split,
``ego`` the boat itself. A phrase may stand for several tokens (``"come alongside"`` → a stop beside).

Words outside the vocabulary are ignored (and listed in a warning) unless they name what cannot be
placed: a colour outside the seven (``FOREIGN_COLORS``), an action no boat does (``FOREIGN_ACTIONS``),
or the noun after a landmark preposition that is no landmark (``LANDMARK_PREPOSITIONS``, unless it is
one of the river's own words, ``SCENERY``).
"""

from __future__ import annotations

import re

NUMBERS = {"one": 1, "two": 2, "three": 3, "four": 4, "1": 1, "2": 2, "3": 3, "4": 4, "single": 1, "double": 2,
           "twin": 2, "triple": 3}
ORDINALS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "1st": 1, "2nd": 2, "3rd": 3, "4th": 4}

CATEGORY_PHRASES: dict[str, tuple[str, ...]] = {
    "bridge_opening": ("opening", "openings", "arch", "arches", "archway", "span", "spans", "gap", "gaps", "passage",
                       "bay", "hole", "channel under"),
    "bridge": ("bridge", "bridges", "viaduct", "footbridge"),
    "light_gate": ("light gate", "lit gate", "gateway", "gate", "gates", "pair of lit posts", "lit posts",
                   "beacon gate", "light posts"),
    "direction_sign": ("direction sign", "arrow sign", "signpost", "sign post", "signboard", "sign board",
                       "marker board", "arrow board", "sign", "road sign", "arrow on a board", "board with an arrow",
                       "arrow", "arrows", "board", "signs", "indicator"),
    "lighthouse": ("lighthouse", "light tower", "light house", "beacon"),
    "building": ("office block", "large building", "building", "block", "warehouse", "edifice", "apartment block"),
    "house": ("small house", "house", "cottage", "home", "houses"),
    "tower": ("tall tower", "tower", "water tower", "silo"),
    "crane": ("harbour crane", "harbor crane", "cargo crane", "crane"),
    "dock": ("landing stage", "dock", "jetty", "pier", "wharf", "quay", "landing", "quayside", "mooring"),
    "moored_boat": ("tied up boat", "moored vessel", "moored boat", "anchored boat", "parked boat", "docked boat",
                    "boat", "vessel", "ship", "barge", "launch", "yacht", "dinghy"),
    "buoy": ("floating marker", "marker buoy", "buoy", "marker"),
    "tree": ("tree", "trees"),
    "lamp_post": ("lamp post", "lamppost", "street light", "streetlight", "lamp"),
    "barrel": ("barrel", "drum"),
    "rock": ("rock", "rocks", "boulder"),
}
COLORS = ("red", "green", "yellow", "blue", "white", "orange", "black")
SIDE_PHRASES: dict[str, tuple[str, ...]] = {
    "left": ("left hand", "leftmost", "left most", "left side", "port side", "portside", "far left", "left", "port",
             "very left"),
    "right": ("right hand", "rightmost", "right most", "right side", "starboard side", "starboardside", "far right",
              "right", "starboard", "very right"),
    "middle": ("centermost", "centremost", "middle", "central", "centre", "center", "centre one", "middle one"),
}
# a side said after its bridge ("under the bridge on its left side", "using the middle one", "keeping to
# the right-hand opening"): after one of these (and "its" / "the"), a side is the bridge's opening's
SIDE_AFTER_BRIDGE = ("on", "to", "by", "along", "down", "via", "using", "through", "keeping to", "keep to",
                     "hugging", "favouring", "favoring", "taking", "at")
# cue phrases for actions
PASS_CUES = ("pass through", "pass under", "pass beneath", "go through", "go under", "go beneath",
             "going through", "going under", "steer through", "steer between", "steer", "head under", "head through",
             "continue under", "continue through", "take", "cruise beneath", "cruise under", "cruise between",
             "cruise through", "cruise", "make your way through", "make your way under", "make your way",
             "thread through", "slip under", "slip through", "aim for", "through", "under", "beneath", "below",
             "between", "cleared", "clear", "navigate", "sail", "travel", "move", "go", "head", "proceed",
             "using", "via", "traverse", "cross", "underneath", "shoot", "transit", "use", "pick", "make way",
             "glide", "slide", "motor", "run", "negotiate", "squeeze", "duck under", "nip", "scoot")
# "go past X": a pass stage of X, whatever X is (a pass cue alone only passes what can be passed through)
PASSBY_CUES = ("go past", "continue past", "carry on past", "keep going past", "cruise past", "motor past",
               "sail past", "steer past", "head past", "move past", "pass by", "go by", "past", "overtake",
               "pass", "passing", "passed")
TURN_CUES = ("turn", "bear", "keep", "veer", "follow", "choose", "take", "branch", "channel", "head", "swing",
             "hang", "alter course", "alter", "bear away", "way", "arm", "branches", "fork off", "turning", "turns",
             "bearing", "veering", "keeping", "following", "follows", "taking")
FORK_WORDS = ("fork", "forks", "forking", "splits", "split", "splitting", "divides", "divide", "dividing",
              "bifurcation", "bifurcates", "junction", "confluence", "parting", "separates")
STOP_CUES = ("come to a stop", "come to a halt", "come to rest", "bring the boat to rest", "bring her to a halt",
             "bring it to a halt", "hold position", "hold station", "wait there", "pull up", "draw up", "moor",
             "halt", "stop", "wait", "rest", "park", "anchor", "heave to", "all stop", "tie up", "tie",
             "make fast", "berth", "finish up", "finish", "conclude", "end up", "pull in", "pull over",
             "hold there", "hold here", "stay put", "brake", "stopping", "stops", "halting", "mooring up",
             "stay there", "remain there", "idle", "drop anchor", "tie off", "terminate", "standstill",
             "stopped", "halted", "cease motion", "cut the engine", "kill the engine", "stand still")
# phrases that stand for several tokens
COMPOUND_CUES = {"come alongside": "act:stop rel:beside", "come up alongside": "act:stop rel:beside",
                 "bring her alongside": "act:stop rel:beside", "come to port": "act:turn side:left",
                 "come to starboard": "act:turn side:right"}
SEEK_CUES = ("until you see", "until", "comes into view", "come into view", "towards", "toward", "for", "to",
             "look for", "keep an eye out for", "come to", "come up on", "get to", "arrive at", "arrive",
             "approach", "appears", "coming up", "make for", "watch for", "look out for", "spot", "find",
             "shows up", "show up", "turns up", "pops up", "in sight", "into sight", "becomes visible",
             "is visible", "appear", "emerges", "looms", "comes up", "come up")
BEFORE_PHRASES = ("just before reaching", "before reaching", "just short of", "short of", "just before", "before",
                  "in front of", "in front", "ahead of", "prior to")
NEAR_PHRASES = ("next to", "close to", "near", "nearby", "beside", "by", "alongside", "along", "adjacent to",
                "at side of", "at the side of", "close by", "near to", "close beside", "up against", "off")
# relation "near"; the rest read as "beside"
NEAR_AS_NEAR = ("next to", "close to", "near", "nearby", "adjacent to", "near to", "close by")
PRONOUNS = ("it", "them", "there", "that one", "this one")
ONE_WORDS = ("one", "ones")
EGO_NOUNS = frozenset({"boat", "vessel", "craft", "ship", "usv", "launch", "yacht", "dinghy"})
# before an ego noun, these make it a landmark ("the green boat", "next to the boat")
EGO_BREAKERS = frozenset({"moored", "tied", "anchored", "parked", "docked", "other", "second", "first", "third"})
INTERJECTION_RIGHT = re.compile(
    r"\bright (?=(before|next|beside|by|in front|alongside|behind|near|against|away|now|up to|up against)\b)")
FOREIGN_COLORS = frozenset("""purple pink brown grey gray silver gold golden violet beige cyan magenta turquoise
maroon navy crimson scarlet teal lime indigo tan cream ivory lilac lavender amber bronze copper""".split())
FOREIGN_ACTIONS = frozenset("""fly flies flying flew land lands landing climb climbs climbing dive dives diving
swim swimming walk walking jump jumping hover hovering teleport submerge submerged road street highway runway
riverbed takeoff ascend descend reverse backwards parachute""".split())
# after these, a noun phrase must hold a landmark (or be the river's own: SCENERY)
LANDMARK_PREPOSITIONS = frozenset("""beside near by alongside before past under beneath through at underneath below
front behind to""".split())
BANK_WORDS = ("bank", "banks", "riverbank", "shore", "shoreline", "embankment", "edge", "water edge", "waterside",
              "river bank", "side of the river")
SCENERY = frozenset("""river rivers water waters bank banks riverbank shore shores shoreline edge edges embankment
side sides channel channels stream waterway course route way end middle centre center pace speed distance point
place spot area moment time while trip journey current flow bend corner mouth surface view arm stretch reach
section part bit plan job thing lane fairway direction metres meters yards feet other one ones left right split
town city village countryside scenery sights view photos photo picture trip tour ride
fork branch junction it them there here this that canal bottom top downstream upstream gap approach same
""".split())

# words that carry no constraint of their own
FILLER = frozenset("""
a an the then and after that once you are have has had its of when reach reaching to your with until see
come comes into view is this next finally afterwards followed please now just so as soon all up on in onto
from for toward towards river water carefully slowly gently safely straight ahead forward onward again
where which will should must can yourself immediately point spot here be being me us we our let lets
drive heading make sure do bit little more further far farther around round reached get
continue continuing going having posts post reach at
bring brings her him us kindly carry carrying down downstream upstream along onwards on off out over across
pointing points pointed showing shows indicating indicates indicated saying says marked reading
big small large tall little wide narrow huge ahead soon later first up then there okay ok
not never avoid ignore dont without but
aboard abeam
""".split())
# before an opening word, a number that is none ("a bridge with several openings"): a description, no count
VAGUE_NUMBERS = frozenset({"several", "many", "multiple", "numerous", "various"})
# in a clause of "the yellow one", these make it another landmark ("the green one after it", "the next one")
ANOTHER_WORDS = frozenset({"next", "another", "after", "beyond", "behind", "following", "further", "farther", "other",
                           "again", "also", "too", "later", "subsequent"})
# the grammar's own connective phrases (split points)
CONNECTIVES = (" and then ", " then ", " after that ", " afterwards ", " followed by this", " finally ", " and ")
