"""The instruction grammar: a table of household requests with their TaskSpec or refusal."""

from __future__ import annotations

import pytest

from anchor.errors import AnchorParseError
from anchor.planning import TemplateProblemGenerator
from anchor.planning.grammar import SUPPORTED_FORMS, parse, singular

R = "robot"

# (instruction, goal atoms, {name: (kind, phrase, region)} for the objects worth pinning down)
ACCEPTED: list[tuple[str, set[str], dict[str, tuple[str, str, str]]]] = [
    # the examples the old parser mis-read
    ("move the bottle from the table to the shelf", {"(in bottle shelf)"},
     {"bottle": ("item", "bottle", "table"), "shelf": ("container", "shelf", "")}),
    ("put away the toy car in the bin", {"(in toy_car bin)"}, {"toy_car": ("item", "toy car", "")}),
    ("get the mug from the kitchen", {f"(holding {R} mug)"}, {"mug": ("item", "mug", "kitchen")}),
    ("put both apples in the basket", {"(in apple_1 basket)", "(in apple_2 basket)"},
     {"apple_1": ("item", "apple", ""), "apple_2": ("item", "apple", "")}),
    ("put two oranges in the bowl", {"(in orange_1 bowl)", "(in orange_2 bowl)"}, {}),
    ("pick up the cup and put it in the sink", {"(in cup sink)"}, {"cup": ("item", "cup", "")}),
    ("tidy the mug into the sink", {"(in mug sink)"}, {}),
    # places
    ("put the orange in the bowl", {"(in orange bowl)"}, {}),
    ("Put the orange into the bowl.", {"(in orange bowl)"}, {}),
    ("place the red mug on the shelf", {"(in red_mug shelf)"}, {"red_mug": ("item", "red mug", "")}),
    ("drop the keys on the table", {"(in keys table)"}, {"keys": ("item", "keys", "")}),
    ("throw the can into the recycling bin", {"(in can recycling_bin)"}, {}),
    ("toss the wrapper in the trash", {"(in wrapper trash)"}, {}),
    ("put the book back on the shelf", {"(in book shelf)"}, {}),
    ("put the book on the shelf back", {"(in book shelf)"}, {}),
    ("put the toy car away in the bin", {"(in toy_car bin)"}, {}),
    ("tidy up the blocks into the box", set(), {}),  # open count: refused below without counts
    ("stash the snacks in the drawer", set(), {}),
    ("put the sponge inside the bucket", {"(in sponge bucket)"}, {}),
    ("put the toy on top of the shelf", {"(in toy shelf)"}, {}),
    ("put a lemon inside of the jar", {"(in lemon jar)"}, {}),
    ("set the plate onto the tray", {"(in plate tray)"}, {}),
    ("load the cup into the dishwasher", {"(in cup dishwasher)"}, {}),
    ("return the remote to the basket", {"(in remote basket)"}, {}),
    ("store the green block in the wooden box", {"(in green_block wooden_box)"},
     {"wooden_box": ("container", "wooden box", "")}),
    ("carry the bottle to the counter", {"(in bottle counter)"}, {}),
    ("bring the book to the shelf", {"(in book shelf)"}, {}),
    ("take the cup to the sink", {"(in cup sink)"}, {}),
    ("leave the mug in the sink", {"(in mug sink)"}, {}),
    ("put the cup in to the sink", {"(in cup sink)"}, {}),
    ("put the apple on to the plate", {"(in apple plate)"}, {}),
    # sources
    ("put the mug from the desk in the sink", {"(in mug sink)"}, {"mug": ("item", "mug", "desk")}),
    ("take the orange out of the box and put it in the bowl", {"(in orange bowl)"},
     {"orange": ("item", "orange", "box")}),
    ("move the cup off the table into the sink", {"(in cup sink)"},
     {"cup": ("item", "cup", "table")}),
    ("put the cup in the sink from the kitchen counter", {"(in cup sink)"},
     {"cup": ("item", "cup", "kitchen counter")}),
    ("grab the banana on the dining table", {f"(holding {R} banana)"},
     {"banana": ("item", "banana", "dining table")}),
    ("find the keys in the kitchen", {"(found keys)"}, {"keys": ("item", "keys", "kitchen")}),
    # lists and coordination
    ("put the orange and the apple in the bowl", {"(in orange bowl)", "(in apple bowl)"}, {}),
    ("move the cup, the plate and the spoon to the tray",
     {"(in cup tray)", "(in plate tray)", "(in spoon tray)"}, {}),
    ("place the mug, the bowl, and the fork in the dishwasher",
     {"(in mug dishwasher)", "(in bowl dishwasher)", "(in fork dishwasher)"}, {}),
    ("put the apple in the bowl and the cup in the sink", {"(in apple bowl)", "(in cup sink)"}, {}),
    ("put the apple in the bowl, then the pear in the box", {"(in apple bowl)", "(in pear box)"}, {}),
    ("put the apple in the bowl and then put the pear in the box",
     {"(in apple bowl)", "(in pear box)"}, {}),
    ("first put the cup in the sink, then put the apple in the bowl",
     {"(in cup sink)", "(in apple bowl)"}, {}),
    ("put the apple and the pear in the bowl and the cup in the sink",
     {"(in apple bowl)", "(in pear bowl)", "(in cup sink)"}, {}),
    ("grab the cup and drop it into the sink", {"(in cup sink)"}, {}),
    ("pick up the mug and the spoon and put them in the sink",
     {"(in mug sink)", "(in spoon sink)"}, {}),
    ("put the orange in the bowl and pick up the cup", {"(in orange bowl)", f"(holding {R} cup)"}, {}),
    ("find the mug and put it in the sink", {"(in mug sink)"}, {}),
    ("find the keys and the wallet", {"(found keys)", "(found wallet)"}, {}),
    ("put the apple in the bowl and also the pear in the box",
     {"(in apple bowl)", "(in pear box)"}, {}),
    # counts
    ("put 2 apples in the basket", {"(in apple_1 basket)", "(in apple_2 basket)"}, {}),
    ("put both of the mugs in the sink", {"(in mug_1 sink)", "(in mug_2 sink)"}, {}),
    ("put the three cups in the sink", {"(in cup_1 sink)", "(in cup_2 sink)", "(in cup_3 sink)"},
     {"cup_3": ("item", "cup", "")}),
    ("put both red apples in the bowl", {"(in red_apple_1 bowl)", "(in red_apple_2 bowl)"},
     {"red_apple_1": ("item", "red apple", "")}),
    ("put two boxes on the shelf", {"(in box_1 shelf)", "(in box_2 shelf)"}, {}),
    ("put two knives in the drawer", {"(in knife_1 drawer)", "(in knife_2 drawer)"}, {}),
    ("put two cherries in the bowl", {"(in cherry_1 bowl)", "(in cherry_2 bowl)"}, {}),
    ("put one apple in the bowl", {"(in apple bowl)"}, {}),
    ("put an orange in the bowl", {"(in orange bowl)"}, {}),
    ("put the glass in the sink", {"(in glass sink)"}, {}),
    # picks
    ("pick up the banana", {f"(holding {R} banana)"}, {}),
    ("pick the banana up", {f"(holding {R} banana)"}, {}),
    ("grab an apple", {f"(holding {R} apple)"}, {}),
    ("fetch me the tv remote", {f"(holding {R} tv_remote)"}, {}),
    ("bring me the book", {f"(holding {R} book)"}, {}),
    ("bring the book to me", {f"(holding {R} book)"}, {}),
    ("hand me the scissors", {f"(holding {R} scissors)"}, {}),
    ("give me the red cup", {f"(holding {R} red_cup)"}, {}),
    ("get the soda can", {f"(holding {R} soda_can)"}, {}),
    ("Grab the blue water-bottle!", {f"(holding {R} blue_water_bottle)"}, {}),
    ("could you grab the mug please", {f"(holding {R} mug)"}, {}),
    ("lift the box", {f"(holding {R} box)"}, {}),
    ("take the apple", {f"(holding {R} apple)"}, {}),
    # finds
    ("find the keys", {"(found keys)"}, {}),
    ("look for the blue bottle", {"(found blue_bottle)"}, {}),
    ("search for my phone", {"(found phone)"}, {}),
    ("where is the remote", {"(found remote)"}, {}),
    ("locate the charger for me", {"(found charger)"}, {}),
    # politeness
    ("Robot, move the banana into the basket now", {"(in banana basket)"}, {}),
    ("can you toss the wrapper into the bin", {"(in wrapper bin)"}, {}),
    ("I want you to put the cup in the sink", {"(in cup sink)"}, {}),
    ("please put the orange in the bowl, thanks", {"(in orange bowl)"}, {}),
]  # fmt: skip
ACCEPTED = [case for case in ACCEPTED if case[1]]

# (instruction, text expected in the message, the quoted unparsed part or "")
REFUSED: list[tuple[str, str, str]] = [
    # the examples the old parser mis-read
    ("put the banana next to the plate", "spatial relations", "next to the plate"),
    ("put the orange in the bowl and not in the basket", "negation", "not in the basket"),
    ("put the orange in the bowl twice", "repetition", "twice"),
    ("put the apples in the basket", "does not say how many", "the apples"),
    # open counts without a count function
    ("put all the apples in the basket", "does not say how many", "all the apples"),
    ("tidy up the blocks into the box", "does not say how many", "the blocks"),
    ("put every cup in the sink", "does not say how many", "every cup"),
    # negation, conditions, repetition
    ("don't put the cup in the sink", "negation", "don't put the cup in the sink"),
    ("do not touch the vase", "negation", ""),
    ("put the cup in the sink unless it is full", "conditions", "unless it is full"),
    ("if the mug is dirty put it in the sink", "conditions", ""),
    ("put the cup in the sink when you are done", "conditions", "when you are done"),
    ("put the apple in the bowl again", "repetition", "again"),
    ("put the cup in the sink three times", "repetition", "times"),
    # relations and references
    ("put the cup behind the plate", "spatial relations", "behind the plate"),
    ("put the mug under the table", "spatial relations", "under the table"),
    ("put the apple in front of the bowl", "spatial relations", "front of the bowl"),
    ("put the cup in the sink or the bowl", "alternatives", "or the bowl"),
    ("put the other cup in the sink", "relative references", "other cup in the sink"),
    ("put the nearest apple in the bowl", "relative references", ""),
    ("put some apples in the bowl", "vague counts", "some apples in the bowl"),
    ("put a few apples in the bowl", "vague counts", ""),
    ("put everything in the bowl", "say which objects", "everything in the bowl"),
    ("put that in the bowl", "say which objects", ""),
    ("put the bag of chips in the cupboard", "'of' phrases", ""),
    # shape errors
    ("dance", "verb 'dance'", "dance"),
    ("go to the kitchen", "verb 'go'", "go"),
    ("make me a sandwich", "verb 'make'", "make"),
    ("put the apple", "no destination", ""),
    ("put in the bowl", "no object", ""),
    ("pick up", "no object", ""),
    ("put the apple in the bowl in the box", "one destination", "in the box"),
    ("put it in the bowl", "does not refer", "it"),
    ("put the cup and the plate in the sink and put it in the bowl", "'it' is ambiguous", "it"),
    ("put the apple in the bowl and", "ends after a conjunction", "and"),
    ("put the apple in the bowl and the basket", "expected a destination", "the basket"),
    ("put one apples in the bowl", "plural but the count is one", "one apples"),
    ("put eleven apples in the bowl", "above ten", "eleven apples in the bowl"),
    ("put 11 apples in the bowl", "count must be 1 to 10", "11"),
    ("put the cups in the bowls", "does not say how many", ""),
    # gripper and final-state conflicts
    ("pick up the apple and the orange", "one gripper", ""),
    ("grab the apple and grab the orange", "one gripper", ""),
    ("put the cup in the sink and then pick it up", "takes 'cup' out again", ""),
    ("put the cup in the sink, then put it in the bowl", "two places", ""),
    ("pick up the cup into the sink", "not to a destination", ""),
    # names
    ("put the bowl in the bowl", "into itself", "the bowl"),
    ("put the robot in the box", "robot itself", "the robot"),
    ("put the cup in the bowl and the bowl in the sink", "both as an item and as a container",
     "the bowl"),
    ("put the big shiny red wooden mug in the bowl", "one to four plain words", ""),
    ("put the " + "a" * 30 + " " + "b" * 30 + " in the bowl", "PDDL-safe", ""),
    ("放苹果到碗里", "non-ASCII", ""),
    ("put the apple in the " + "very " * 80 + "big bowl", "characters", ""),
    ("put the cup; rm -rf / in the sink", "not a plain word", "cup;"),
]  # fmt: skip


def _check(case: tuple[str, set[str], dict[str, tuple[str, str, str]]]) -> None:
    text, goal, objects = case
    spec = TemplateProblemGenerator().generate(text)
    assert {str(a) for a in spec.goal} == goal
    for name, (kind, phrase, region) in objects.items():
        obj = spec.object(name)
        assert (obj.kind, obj.phrase, obj.region) == (kind, phrase, region)
    for atom in spec.goal:
        if atom.predicate == "in":
            assert spec.object(atom.args[0]).kind == "item"
            assert spec.object(atom.args[1]).kind == "container"
    assert set(spec.names) == {a for atom in spec.goal for a in atom.args} - {R}


def test_the_table_is_large_enough() -> None:
    assert len(ACCEPTED) + len(REFUSED) >= 80


@pytest.mark.parametrize("case", ACCEPTED, ids=[c[0][:50] for c in ACCEPTED])
def test_accepted_instructions(case: tuple[str, set[str], dict[str, tuple[str, str, str]]]) -> None:
    _check(case)


@pytest.mark.parametrize(("text", "why", "part"), REFUSED, ids=[r[0][:50] for r in REFUSED])
def test_refused_instructions(text: str, why: str, part: str) -> None:
    with pytest.raises(AnchorParseError) as info:
        TemplateProblemGenerator().generate(text)
    message = str(info.value)
    assert why in message
    if part:
        assert f"could not parse {part!r}" in message
    if text.strip() and len(text) < 300:
        assert SUPPORTED_FORMS in message and "LLMProblemGenerator" in message


def test_open_counts_expand_to_every_matching_object() -> None:
    seen = {"apple": 3, "cup": 0}
    spec = parse("put all the apples in the basket", count=lambda phrase: seen.get(phrase, 0))
    assert {str(a) for a in spec.goal} == {f"(in apple_{k} basket)" for k in (1, 2, 3)}
    assert TemplateProblemGenerator(count=lambda _: 2).generate("put the apples in the bowl") == (
        parse("put both apples in the bowl")
    )
    with pytest.raises(AnchorParseError, match="no 'cup' is in view"):
        parse("put the cups in the sink", count=lambda phrase: seen.get(phrase, 0))


def test_parsing_is_deterministic_and_order_preserving() -> None:
    text = "put the red mug and the small green apple in the wooden box"
    first, second = parse(text), parse(text)
    assert first == second
    assert [(o.name, o.kind, o.phrase) for o in first.objects] == [
        ("red_mug", "item", "red mug"),
        ("small_green_apple", "item", "small green apple"),
        ("wooden_box", "container", "wooden box"),
    ]


@pytest.mark.parametrize(
    ("plural", "single"),
    [("apples", "apple"), ("boxes", "box"), ("cherries", "cherry"), ("knives", "knife"),
     ("dishes", "dish"), ("glasses", "glass"), ("tomatoes", "tomato"), ("toys", "toy")],
)  # fmt: skip
def test_singular(plural: str, single: str) -> None:
    assert singular(plural) == (single, True)
    assert singular(single)[0] == single
    assert singular("keys") == ("keys", False) and singular("glass") == ("glass", False)
