"""The rule decomposer's vocabulary: phrases mapped to canonical tokens, and the words it may ignore.

Longer phrases win (``"light gate"`` before ``"light"``). A canonical token is ``KIND:value``:
``cat:`` a category, ``color:``, ``side:``, ``dir:`` (a turn's direction word), ``ord:``, ``count:``,
``act:`` an action cue (pass, turn, stop), ``rel:`` a stopping relation, ``ref:it`` a pronoun.
"""

from __future__ import annotations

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
                       "marker board", "arrow board", "sign", "road sign"),
    "lighthouse": ("lighthouse", "light tower", "light house", "beacon"),
    "building": ("office block", "large building", "building", "block", "warehouse", "edifice", "apartment block"),
    "house": ("small house", "house", "cottage", "home", "houses"),
    "tower": ("tall tower", "tower", "water tower", "silo"),
    "crane": ("harbour crane", "harbor crane", "cargo crane", "crane"),
    "dock": ("landing stage", "dock", "jetty", "pier", "wharf", "quay", "landing", "quayside", "mooring"),
    "moored_boat": ("tied up boat", "moored vessel", "moored boat", "boat", "vessel", "ship",
                    "barge", "launch"),
    "buoy": ("floating marker", "marker buoy", "buoy", "marker"),
    "tree": ("tree", "trees"),
    "lamp_post": ("lamp post", "lamppost", "street light", "streetlight", "lamp"),
    "barrel": ("barrel", "drum"),
    "rock": ("rock", "rocks", "boulder"),
}
COLORS = ("red", "green", "yellow", "blue", "white", "orange", "black")
SIDE_PHRASES: dict[str, tuple[str, ...]] = {
    "left": ("left hand", "leftmost", "left most", "left side", "port side", "far left", "left", "port"),
    "right": ("right hand", "rightmost", "right most", "right side", "starboard side", "far right", "right",
              "starboard"),
    "middle": ("centermost", "centremost", "middle", "central", "centre", "center", "centre one", "middle one"),
}
# cue phrases for actions
PASS_CUES = ("pass through", "pass under", "pass beneath", "pass", "passing", "go through", "go under", "go beneath",
             "going through", "going under", "steer through", "steer between", "steer", "head under", "head through",
             "continue under", "continue through", "take", "cruise beneath", "cruise under", "cruise between",
             "cruise through", "cruise", "make your way through", "make your way under", "make your way",
             "thread through", "slip under", "slip through", "aim for", "through", "under", "beneath", "below",
             "between", "cleared", "clear", "passed", "navigate", "sail", "travel", "move", "go", "head", "proceed",
             "using", "via", "traverse", "cross")
TURN_CUES = ("turn", "bear", "keep", "veer", "follow", "choose", "take", "branch", "channel", "fork", "splits",
             "split", "divides", "forks", "head")
STOP_CUES = ("come to a stop", "come to a halt", "come to rest", "bring the boat to rest", "bring her to a halt",
             "bring it to a halt", "hold position", "hold station", "wait there", "pull up", "draw up", "moor",
             "halt", "stop", "wait", "rest", "park", "stay", "anchor")
BEFORE_PHRASES = ("just before reaching", "before reaching", "just short of", "short of", "just before", "before",
                  "in front of", "ahead of", "prior to")
NEAR_PHRASES = ("next to", "close to", "near", "nearby", "beside", "by", "alongside", "along")
NEAR_AS_NEAR = ("next to", "close to", "near", "nearby")  # relation "near"; the rest read as "beside"
PRONOUNS = ("it", "them", "there")

# words that carry no constraint of their own
FILLER = frozenset("""
a an the then and after that once you are have has had its of when reach reaching to your with until see
come comes into view is this next finally afterwards followed please now just so as soon all up on in onto
from for toward towards river water carefully slowly gently safely straight ahead forward onward again
where which will should must can yourself immediately point spot here be being me us we our let lets
drive heading past make sure do bit little more further far farther around round reached get
continue continuing going having posts post reach at
""".split())
# the grammar's own connective phrases (split points)
CONNECTIVES = (" and then ", " then ", " after that ", " afterwards ", " followed by this", " finally ", " and ")
