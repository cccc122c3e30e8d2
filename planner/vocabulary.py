"""The nouns and verbs skill code may use (what each verb does and accepts: `planner.verbs`).

Why one module: the planner, the executor and the benchmarks must agree on the
canonical names (``"kitchen counter"``, never ``"counter"``). docs/SKILLS.md fixes a
core vocabulary; it is reproduced here verbatim and never renamed. The
extended vocabulary adds the many more household nouns the dataset generator
needs (the SLAP paper used more than 150 movable objects) and every category
name the simulated apartment uses, so the executor can validate any plan that
refers to something in the scene.

Everything here is immutable (tuples, frozensets, read-only mappings): ordered
tuples keep the generator deterministic, because iteration over a frozenset of
strings changes with Python's hash seed.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType


class Verb(StrEnum):
    """The ten skill verbs of the docs/SKILLS.md grammar, in the order it lists them."""

    GOTO = "goto"
    PICK_UP = "pick_up"
    PLACE_ON = "place_on"
    PLACE_IN = "place_in"
    OPEN_OBJECT = "open_object"
    CLOSE_OBJECT = "close_object"
    POUR_INTO = "pour_into"
    WIPE = "wipe"
    TAKE_FROM_HUMAN = "take_from_human"
    HAND_OVER = "hand_over"


class Kind(StrEnum):
    """Roles a noun can play; one noun may play several (a bowl is movable and a pour target)."""

    MOVABLE = "movable"
    SPILLABLE = "spillable"
    WIPE_TOOL = "wipe tool"
    SURFACE = "surface"
    ARTICULATED = "articulated receptacle"
    POUR_TARGET = "pour target"
    WIPE_TARGET = "wipe target"
    HUMAN = "human"


HUMAN = "human"

# --- Core vocabulary: docs/SKILLS.md, verbatim -----------------------------------------------------------

CORE_MOVABLE: tuple[str, ...] = (
    "bottle", "water bottle", "cup", "mug", "bowl", "plate", "spoon", "lemon", "apple", "banana",
    "sponge", "brush", "towel", "book", "remote", "phone", "keys", "toy",
)  # fmt: skip
CORE_SPILLABLE: tuple[str, ...] = ("cup of coffee", "glass of water", "bowl of jelly beans", "cup of candies")
CORE_WIPE_TOOLS: tuple[str, ...] = ("sponge", "brush", "towel")
CORE_SURFACES: tuple[str, ...] = (
    "table",
    "kitchen counter",
    "coffee table",
    "shelf",
    "desk",
    "nightstand",
    "sofa",
)
CORE_ARTICULATED: tuple[str, ...] = ("drawer", "top drawer", "bottom drawer", "cabinet", "fridge")
CORE_POUR_TARGETS: tuple[str, ...] = ("bowl", "sink", "pot")
CORE_WIPE_TARGETS: tuple[str, ...] = ("table", "kitchen counter", "coffee table", "desk")

# --- Where "put away the X" puts X ------------------------------------------------------------------
#
# HOME_GROUPS is the documented put-away table: each row is (home, reason, objects). A home is
# always a receptacle the simulated apartment has (SIM_APARTMENT_RECEPTACLES), so every put-away
# plan can be executed there; the sink is never a home because place_on/place_in cannot target it.
# The rows follow where things usually live in a home: perishables in the fridge, dishes,
# cookware, dry food and cleaning supplies in the (kitchen) cabinet, cutlery and small everyday
# items in the drawer, stationery in the top drawer, clothes, tools and toys in the bottom drawer,
# books, decoration and linen on the shelf, and so on. Every movable object has exactly one home;
# the grouping also serves as the object's category.

HOME_GROUPS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("fridge", "perishable food and cold drinks", (
        "bottle", "water bottle", "soda can", "lemon", "lime", "milk carton", "juice box", "yogurt cup",
        "cheese", "butter", "egg carton", "ketchup bottle", "mustard bottle", "jam jar", "mayonnaise jar",
        "pickle jar", "lettuce", "carrot", "tomato", "cucumber", "celery", "broccoli", "bell pepper",
        "grapes", "strawberries", "salad container", "leftovers container", "beer can",
        "orange juice carton", "cream cheese", "hot sauce bottle",
        "glass of milk", "glass of juice", "glass of lemonade", "pitcher of lemonade", "bowl of soup",
        "bowl of pasta", "cup of ice", "bowl of cherries",
    )),
    ("kitchen counter", "fruit that ripens at room temperature, bread and counter-top kitchenware", (
        "banana", "apple", "orange", "pear", "peach", "avocado", "mango", "kiwi", "plum", "onion", "potato",
        "garlic", "bread loaf", "kettle", "cutting board", "paper towel roll", "paper towel",
        "cup of coffee", "glass of water", "cup of tea", "mug of coffee", "mug of tea", "cup of water",
        "cup of hot chocolate", "pitcher of water",
    )),
    ("cabinet", "dishes, cookware, dry food, cleaning supplies, toiletries and medicine", (
        "cup", "mug", "bowl", "plate", "glass", "wine glass", "saucer", "teapot", "pitcher", "serving bowl",
        "salad bowl", "cereal bowl", "mixing bowl", "measuring cup",
        "pot", "pan", "frying pan", "saucepan", "baking tray", "colander", "casserole dish", "muffin tin",
        "lunch box", "thermos", "food container", "grater",
        "cereal box", "pasta box", "rice bag", "soup can", "tuna can", "cracker box", "coffee can",
        "tea box", "sugar jar", "flour bag", "peanut butter jar", "honey jar", "spice jar", "salt shaker",
        "pepper shaker", "olive oil bottle", "vinegar bottle", "granola bar", "cookie box", "popcorn bag",
        "dish soap", "spray bottle", "detergent bottle",
        "sponge", "brush", "scrub brush", "rag", "cloth", "dish cloth", "microfiber cloth", "duster",
        "wet wipe", "cleaning cloth",
        "pill bottle", "vitamin bottle", "bandage box", "first aid kit", "thermometer",
        "toothbrush", "toothpaste", "soap bar", "shampoo bottle", "lotion bottle", "comb", "razor",
        "deodorant",
        "bowl of jelly beans", "cup of candies", "bowl of cereal", "bowl of rice", "bowl of popcorn",
        "bowl of nuts", "jar of beans", "cup of sugar", "cup of flour", "bowl of chips",
    )),
    ("drawer", "cutlery, kitchen utensils and small everyday things", (
        "spoon", "fork", "knife", "butter knife", "teaspoon", "chopsticks", "spatula", "ladle", "whisk",
        "tongs", "peeler", "can opener", "bottle opener", "corkscrew", "measuring spoon", "keys", "wallet",
        "sunglasses", "batteries", "flashlight", "lighter", "dish towel", "napkin",
    )),
    ("top drawer", "stationery and desk supplies", (
        "stapler", "pen", "pencil", "marker", "highlighter", "eraser", "scissors", "tape", "glue stick",
        "ruler", "calculator", "sticky notes", "envelope", "usb drive", "charging cable", "glasses case",
        "notepad",
    )),
    ("bottom drawer", "clothes, tools and toys", (
        "socks", "t-shirt", "sweater", "scarf", "gloves", "hat", "belt", "hammer", "screwdriver", "wrench",
        "pliers", "tape measure", "toy", "toy car", "rubber duck", "ball", "building blocks", "doll",
        "yo-yo", "action figure",
    )),
    ("shelf", "books, media, decoration, linen and storage baskets", (
        "book", "magazine", "notebook", "photo album", "dvd", "board game", "video game", "picture frame",
        "candle", "vase", "figurine", "plant pot", "camera", "trophy", "globe", "binoculars", "piggy bank",
        "basket", "towel", "shoe", "speaker",
    )),
    ("desk", "computer equipment", (
        "laptop", "tablet", "headphones", "keyboard", "computer mouse", "webcam", "desk lamp",
    )),
    ("nightstand", "things used in bed", (
        "phone", "alarm clock", "tissue box", "reading glasses", "earbuds", "e-reader", "lip balm",
        "hand cream", "watch",
    )),
    ("coffee table", "living-room things", ("remote", "coaster", "game controller")),
    ("bed", "bedding", ("pillow", "blanket", "teddy bear", "pajamas")),
    ("sofa", "sofa furnishings", ("cushion", "throw blanket")),
    ("chair", "things hung over a chair", ("backpack", "jacket", "handbag")),
    ("chest of drawers", "things kept on top of the chest of drawers", (
        "jewelry box", "perfume bottle", "hand mirror",
    )),
)  # fmt: skip

# --- Extended vocabulary ----------------------------------------------------------------------------

EXTENDED_SPILLABLE: tuple[str, ...] = (
    "cup of tea", "mug of coffee", "mug of tea", "glass of juice", "glass of milk", "cup of water",
    "glass of lemonade", "cup of hot chocolate", "pitcher of water", "pitcher of lemonade", "cup of ice",
    "bowl of cereal", "bowl of soup", "bowl of rice", "bowl of popcorn", "bowl of nuts", "bowl of pasta",
    "bowl of cherries", "bowl of chips", "jar of beans", "cup of sugar", "cup of flour",
)  # fmt: skip
EXTENDED_WIPE_TOOLS: tuple[str, ...] = (
    "rag", "cloth", "paper towel", "dish cloth", "scrub brush", "microfiber cloth", "duster", "wet wipe",
    "napkin", "dish towel", "cleaning cloth",
)  # fmt: skip
EXTENDED_SURFACES: tuple[str, ...] = (
    "chair", "bed", "chest of drawers", "dining table", "side table", "bookshelf", "windowsill", "tv stand",
    "bench", "ottoman", "dresser", "bathroom counter", "kitchen island", "end table", "stool", "armchair",
)  # fmt: skip
EXTENDED_ARTICULATED: tuple[str, ...] = (
    "freezer", "microwave", "oven", "dishwasher", "kitchen cabinet", "bathroom cabinet", "medicine cabinet",
    "wardrobe", "cupboard", "pantry", "filing cabinet", "middle drawer", "desk drawer", "nightstand drawer",
    "kitchen drawer",
)  # fmt: skip
EXTENDED_POUR_TARGETS: tuple[str, ...] = (
    "basket", "bucket", "pan", "mixing bowl", "salad bowl", "serving bowl", "saucepan", "pitcher", "mug",
    "cup", "plant pot", "trash can", "kettle",
)  # fmt: skip
EXTENDED_WIPE_TARGETS: tuple[str, ...] = (
    "dining table", "side table", "nightstand", "kitchen island", "bathroom counter", "windowsill",
    "tv stand", "end table", "shelf", "dresser",
)  # fmt: skip

# Nouns that are not home objects but can be poured into (fixed fixtures or large bins).
_FIXED_POUR_TARGETS = ("sink", "trash can")

# Grammatical number for instruction templates ("put them", "these keys").
PLURAL_NOUNS: frozenset[str] = frozenset({
    "keys", "grapes", "strawberries", "chopsticks", "tongs", "batteries", "sunglasses", "scissors",
    "socks", "gloves", "building blocks", "headphones", "earbuds", "reading glasses", "pajamas",
    "sticky notes",
})  # fmt: skip

# Everyday words people use for a canonical noun. Instructions may use them; skill code never does.
NOUN_ALIASES: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "fridge": ("refrigerator",),
    "kitchen counter": ("counter", "countertop"),
    "sofa": ("couch",),
    "remote": ("remote control", "tv remote"),
    "phone": ("cell phone", "smartphone"),
    "nightstand": ("bedside table",),
})  # fmt: skip

# The category names the simulated apartment (worlds/) uses. They are listed here so that the
# generator keeps them in the training split and the tests can check they are all valid nouns.
SIM_APARTMENT_OBJECTS: tuple[str, ...] = (
    "bottle", "cup", "mug", "bowl", "basket", "lemon", "apple", "sponge", "plate", "spoon", "pot",
    "cup of candies", "banana", "brush", "towel", "book", "remote", "phone", "keys", "toy", "soda can",
    "candle", "vase", "tissue box", "shoe", "stapler", "glasses case", "salt shaker",
)  # fmt: skip
SIM_APARTMENT_RECEPTACLES: tuple[str, ...] = (
    "table", "kitchen counter", "sink", "coffee table", "shelf", "desk", "nightstand", "sofa", "chair",
    "bed", "cabinet", "fridge", "drawer", "top drawer", "bottom drawer", "chest of drawers", "human",
)  # fmt: skip

_CANONICAL_NOUN = re.compile(r"[a-z0-9]+(?:[- ][a-z0-9]+)*")


def is_canonical_noun(text: str) -> bool:
    """True for lowercase words joined by single spaces or hyphens (no quotes, no outer spaces)."""
    return _CANONICAL_NOUN.fullmatch(text) is not None


def _merge(*groups: Iterable[str]) -> tuple[str, ...]:
    """Concatenate in order, dropping repeats, so tuples stay ordered and duplicate-free."""
    seen: dict[str, None] = {}
    for group in groups:
        for name in group:
            seen.setdefault(name, None)
    return tuple(seen)


@dataclass(frozen=True)
class Vocabulary:
    """A closed set of canonical nouns, each tagged with the roles it can play.

    Attributes are ordered tuples (the generator iterates them); lookups go through
    ``kinds_of``. ``__post_init__`` enforces the invariants the planner relies on:
    spillables and wipe tools are movable, wipe targets are surfaces, surfaces and
    articulated receptacles are disjoint (so ``{x} to {z}`` phrasings never mean two
    different plans), every noun is canonical, and ``human`` is only the person.
    """

    movable: tuple[str, ...]
    spillable: tuple[str, ...]
    wipe_tools: tuple[str, ...]
    surfaces: tuple[str, ...]
    articulated: tuple[str, ...]
    pour_targets: tuple[str, ...]
    wipe_targets: tuple[str, ...]
    human: str = HUMAN
    _kinds: Mapping[str, frozenset[Kind]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        groups = {
            Kind.MOVABLE: self.movable,
            Kind.SPILLABLE: self.spillable,
            Kind.WIPE_TOOL: self.wipe_tools,
            Kind.SURFACE: self.surfaces,
            Kind.ARTICULATED: self.articulated,
            Kind.POUR_TARGET: self.pour_targets,
            Kind.WIPE_TARGET: self.wipe_targets,
        }
        kinds: dict[str, set[Kind]] = {}
        for kind, names in groups.items():
            if len(set(names)) != len(names):
                raise ValueError(f"duplicate nouns among the {kind} names")
            for name in names:
                if not is_canonical_noun(name):
                    raise ValueError(
                        f"{kind} name {name!r} is not canonical (lowercase words, single spaces)"
                    )
                kinds.setdefault(name, set()).add(kind)
        if self.human in kinds:
            raise ValueError(f"{self.human!r} names the person and cannot also be an object or receptacle")
        kinds[self.human] = {Kind.HUMAN}
        movable = set(self.movable)
        for sub, kind in ((self.spillable, Kind.SPILLABLE), (self.wipe_tools, Kind.WIPE_TOOL)):
            if stray := sorted(set(sub) - movable):
                raise ValueError(f"every {kind} must also be movable; not movable: {stray}")
        if stray := sorted(set(self.wipe_targets) - set(self.surfaces)):
            raise ValueError(f"every wipe target must be a surface; not surfaces: {stray}")
        if both := sorted(set(self.surfaces) & set(self.articulated)):
            raise ValueError(f"a noun cannot be both a surface and an articulated receptacle: {both}")
        frozen = {name: frozenset(k) for name, k in kinds.items()}
        object.__setattr__(self, "_kinds", MappingProxyType(frozen))

    @property
    def names(self) -> frozenset[str]:
        """Every noun the vocabulary knows, the person included."""
        return frozenset(self._kinds)

    def kinds_of(self, noun: str) -> frozenset[Kind]:
        """The roles ``noun`` can play; empty for a noun the vocabulary does not know."""
        return self._kinds.get(noun, frozenset())

    def members(self, kind: Kind) -> tuple[str, ...]:
        """The nouns of one role, in their declared order."""
        return {
            Kind.MOVABLE: self.movable,
            Kind.SPILLABLE: self.spillable,
            Kind.WIPE_TOOL: self.wipe_tools,
            Kind.SURFACE: self.surfaces,
            Kind.ARTICULATED: self.articulated,
            Kind.POUR_TARGET: self.pour_targets,
            Kind.WIPE_TARGET: self.wipe_targets,
            Kind.HUMAN: (self.human,),
        }[kind]


CORE_VOCABULARY = Vocabulary(
    movable=_merge(CORE_MOVABLE, CORE_SPILLABLE),
    spillable=CORE_SPILLABLE,
    wipe_tools=CORE_WIPE_TOOLS,
    surfaces=CORE_SURFACES,
    articulated=CORE_ARTICULATED,
    pour_targets=CORE_POUR_TARGETS,
    wipe_targets=CORE_WIPE_TARGETS,
)
"""Only the docs/SKILLS.md nouns; handy for small examples and prompts."""

VOCABULARY = Vocabulary(
    movable=_merge(CORE_MOVABLE, CORE_SPILLABLE, (name for _, _, names in HOME_GROUPS for name in names)),
    spillable=_merge(CORE_SPILLABLE, EXTENDED_SPILLABLE),
    wipe_tools=_merge(CORE_WIPE_TOOLS, EXTENDED_WIPE_TOOLS),
    surfaces=_merge(CORE_SURFACES, EXTENDED_SURFACES),
    articulated=_merge(CORE_ARTICULATED, EXTENDED_ARTICULATED),
    pour_targets=_merge(CORE_POUR_TARGETS, EXTENDED_POUR_TARGETS, _FIXED_POUR_TARGETS),
    wipe_targets=_merge(CORE_WIPE_TARGETS, EXTENDED_WIPE_TARGETS),
)
"""The full vocabulary: core nouns first, then the extensions. The default everywhere."""

HOME_RECEPTACLES: Mapping[str, str] = MappingProxyType(
    {name: home for home, _, names in HOME_GROUPS for name in names}
)
"""Movable object -> the receptacle "put away the X" puts it in or on (see HOME_GROUPS)."""


def home_of(noun: str) -> str:
    """Where "put away the <noun>" takes it; raises KeyError naming the accepted objects."""
    try:
        return HOME_RECEPTACLES[noun]
    except KeyError:
        raise KeyError(
            f"no home receptacle for {noun!r}; put-away knows the movable objects of the vocabulary"
        ) from None


def all_category_names(vocabulary: Vocabulary = VOCABULARY) -> frozenset[str]:
    """Every canonical noun: objects, surfaces, receptacles, pour targets and ``human``."""
    return vocabulary.names
