"""Constrained decoding: the model can only write skill code the grammar accepts, with vocabulary nouns.

How skill code becomes tokens (``SkillCodec``). A plan is written as segments,
each tokenized on its own and in a fixed context, so the same call always has
the same tokens, in training, in prompts and in decoding:

    OPEN[verb]  = tokens of ``goto("``            (one per verb)
    NOUN[noun]  = tokens of ``kitchen counter``   (one per vocabulary noun)
    CLOSE       = tokens of ``")`` + newline
    END         = tokens of a newline: a blank line ends the plan

How decoding runs (``decode_plan``). Two token tries drive a two-state machine:
at the start of a call the allowed continuations are the OPEN sequences (plus
END once a call exists; only END after ``max_calls``); after a verb they are the
NOUN+CLOSE sequences of the nouns that verb accepts (``VERB_ARGUMENT_KINDS``, so
``place_in`` can only name an articulated receptacle). Walking a trie, a node
with one child is *forced*: its token is appended without asking the model. A
node with several children is a *decision*: every token appended since the last
decision is fed to the model in one forward pass (about the cost of one token
here), and the greedy choice among the allowed children is taken. A plan is
about 50 tokens but has only about 16 decisions.

Drafts cut that further: given a guessed plan, the decoder feeds all of its
remaining tokens at once and walks them, accepting each decision the model's
greedy choice agrees with; at the first disagreement it takes the model's token,
drops the rest of the draft from the KV cache and goes on (re-drafting at the
next call). The plan is the one greedy decoding writes, up to floating-point
rounding (a batched forward pass does not round exactly like token-by-token
ones); a right draft costs one forward pass for prompt and plan together.

Why segments and not whole-text tokenization: byte-pair merges across a
boundary depend on the neighbours (``("k`` could merge differently from ``("``
+ ``k``), which would make one call have several spellings; fixing the
segmentation gives one spelling and lets a trie enumerate it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import torch

from planner.grammar import Plan, SkillCall, format_plan
from planner.verbs import VERB_ARGUMENT_KINDS
from planner.vocabulary import VOCABULARY, Verb, Vocabulary

OPEN_CONTEXT = "x\n"  # what precedes a verb: the end of a line
NOUN_CONTEXT = 'goto("'  # what precedes a noun
CLOSE_TEXT = '")\n'
END_TEXT = "\n"
DEFAULT_MAX_CALLS = 8


class CodecError(ValueError):
    """A tokenizer cannot spell skill code segment by segment (raised when the codec is built)."""


@dataclass(frozen=True)
class End:
    """The END leaf of the call-start trie: the plan is complete."""


END = End()


@dataclass
class TrieNode:
    """One node of a token trie; a leaf carries the value its path spells (a verb, a noun or END)."""

    children: dict[int, TrieNode] = field(default_factory=dict)
    value: Any = None
    _ids: torch.Tensor | None = field(default=None, repr=False)

    @property
    def is_leaf(self) -> bool:
        return not self.children

    @property
    def child_ids(self) -> torch.Tensor:
        """The allowed next tokens as a long tensor (cached: decoding asks for it at every decision)."""
        if self._ids is None:
            self._ids = torch.tensor(sorted(self.children), dtype=torch.long)
        return self._ids

    def insert(self, tokens: Sequence[int], value: Any) -> None:
        node = self
        for token in tokens:
            if node.value is not None:
                raise CodecError(f"the spelling of {node.value!r} is a prefix of another ({value!r})")
            node = node.children.setdefault(token, TrieNode())
        if node.children or node.value is not None:
            raise CodecError(f"{value!r} is spelled by the same tokens as, or a prefix of, another entry")
        node.value = value

    def walk(self, tokens: Sequence[int]) -> Iterator[tuple[TrieNode, int]]:
        """(node, token taken from it) along ``tokens``; raises KeyError off the trie."""
        node = self
        for token in tokens:
            yield node, token
            node = node.children[token]
        if not node.is_leaf:
            raise KeyError("the token sequence stops inside the trie")


def _segment(tokenizer: Any, context: str, text: str) -> tuple[int, ...]:
    """Tokens of ``text`` as they follow ``context``; checked to decode back to ``text``.

    Tokenizing in context matters for SentencePiece tokenizers, which would
    otherwise give a standalone ``kitchen`` a leading space.
    """
    before = tokenizer(context, add_special_tokens=False)["input_ids"]
    both = tokenizer(context + text, add_special_tokens=False)["input_ids"]
    alone = tokenizer(text, add_special_tokens=False)["input_ids"]
    ids = both[len(before) :] if both[: len(before)] == before else alone
    if not ids or tokenizer.decode(before + list(ids)) != tokenizer.decode(before) + text:
        raise CodecError(f"the tokenizer cannot spell {text!r} as its own segment after {context!r}")
    return tuple(ids)


@dataclass(frozen=True)
class SkillCodec:
    """Skill code <-> token ids for one tokenizer and vocabulary, and the tries decoding walks."""

    open_ids: Mapping[Verb, tuple[int, ...]]
    noun_ids: Mapping[str, tuple[int, ...]]
    close_ids: tuple[int, ...]
    end_ids: tuple[int, ...]
    first_call: TrieNode
    next_call: TrieNode
    last_call: TrieNode
    nouns_for: Mapping[Verb, TrieNode]
    vocabulary: Vocabulary

    @classmethod
    def build(cls, tokenizer: Any, vocabulary: Vocabulary = VOCABULARY) -> SkillCodec:
        open_ids = {verb: _segment(tokenizer, OPEN_CONTEXT, f'{verb.value}("') for verb in Verb}
        noun_ids = {noun: _segment(tokenizer, NOUN_CONTEXT, noun) for noun in sorted(vocabulary.names)}
        close_ids = _segment(tokenizer, NOUN_CONTEXT + "table", CLOSE_TEXT)
        end_ids = _segment(tokenizer, CLOSE_TEXT, END_TEXT)
        return cls._assemble(open_ids, noun_ids, close_ids, end_ids, vocabulary)

    @classmethod
    def _assemble(cls, open_ids: Mapping[Verb, tuple[int, ...]], noun_ids: Mapping[str, tuple[int, ...]],
                  close_ids: tuple[int, ...], end_ids: tuple[int, ...], vocabulary: Vocabulary) -> SkillCodec:
        """The tries over ``open_ids``' verbs and ``noun_ids``' nouns; a verb none of the nouns
        fits is left out, so decoding never reaches a call it cannot finish."""
        nouns_for: dict[Verb, TrieNode] = {}
        for verb in open_ids:
            trie = TrieNode()
            for noun, ids in noun_ids.items():
                if vocabulary.kinds_of(noun) & VERB_ARGUMENT_KINDS[verb]:
                    trie.insert(ids + close_ids, noun)
            if trie.children:
                nouns_for[verb] = trie
        first_call, next_call, last_call = TrieNode(), TrieNode(), TrieNode()
        for verb in nouns_for:
            first_call.insert(open_ids[verb], verb)
            next_call.insert(open_ids[verb], verb)
        next_call.insert(end_ids, END)
        last_call.insert(end_ids, END)
        return cls(
            MappingProxyType({verb: open_ids[verb] for verb in nouns_for}), MappingProxyType(dict(noun_ids)),
            close_ids, end_ids, first_call, next_call, last_call, MappingProxyType(nouns_for), vocabulary,
        )  # fmt: skip

    def within(self, nouns: frozenset[str], verbs: frozenset[Verb] | None = None) -> SkillCodec:
        """The codec restricted to ``nouns`` (and ``verbs``, default all): decoding with it can
        only write plans that stay within them, the same tokens spelling the same calls. The
        planner restricts each instruction's decoding to what it grounds (`planner.grounding`),
        so a plan never names what the instruction gave no reason to name; a few nouns make
        the tries small, and each is built in well under a millisecond."""
        kept_verbs = {verb: ids for verb, ids in self.open_ids.items() if verbs is None or verb in verbs}
        kept_nouns = {noun: ids for noun, ids in self.noun_ids.items() if noun in nouns}
        return self._assemble(kept_verbs, kept_nouns, self.close_ids, self.end_ids, self.vocabulary)

    def call_trie(self, calls_so_far: int, max_calls: int = DEFAULT_MAX_CALLS) -> TrieNode:
        """What may come at the start of a line: a verb, END, or (after ``max_calls``) only END."""
        if calls_so_far >= max_calls:
            return self.last_call
        return self.first_call if calls_so_far == 0 else self.next_call

    def encode_call(self, call: SkillCall) -> list[int]:
        try:
            noun = self.noun_ids[call.arg]
        except KeyError:
            raise CodecError(f"{call.arg!r} is not a vocabulary noun, so skill code cannot spell it") from None
        return [*self.open_ids[call.verb], *noun, *self.close_ids]

    def encode_plan(self, plan: Plan) -> list[int]:
        """The tokens of a complete plan, END included."""
        ids: list[int] = []
        for call in plan:
            ids.extend(self.encode_call(call))
        ids.extend(self.end_ids)
        return ids

    def draft_ids(self, calls: Sequence[SkillCall], calls_so_far: int, max_calls: int = DEFAULT_MAX_CALLS) -> list[int]:
        """Tokens of ``calls`` then END, as a continuation after ``calls_so_far`` calls.

        Stops before the first call the grammar would not allow there (a verb or noun
        outside the codec, a noun the verb does not take, or one past ``max_calls``);
        empty if none is allowed.
        """
        ids: list[int] = []
        count = calls_so_far
        for call in calls:
            if count >= max_calls or call.verb not in self.open_ids or call.arg not in self.noun_ids or not (
                self.vocabulary.kinds_of(call.arg) & VERB_ARGUMENT_KINDS[call.verb]
            ):
                break
            ids.extend(self.encode_call(call))
            count += 1
        if count == calls_so_far:
            return []
        return ids + list(self.end_ids)

    def decisions(self, plan: Plan, max_calls: int = DEFAULT_MAX_CALLS) -> list[tuple[int, TrieNode]]:
        """For each token of ``encode_plan(plan)``: (index, node) where the model had a choice.

        Training puts its loss on exactly these positions, over the node's allowed
        tokens: forced tokens are never the model's to choose.
        """
        out: list[tuple[int, TrieNode]] = []
        index = 0

        def follow(trie: TrieNode, tokens: Sequence[int]) -> None:
            nonlocal index
            for node, _ in trie.walk(tokens):
                if len(node.children) > 1:
                    out.append((index, node))
                index += 1

        for number, call in enumerate(plan):
            follow(self.call_trie(number, max_calls), self.open_ids[call.verb])
            follow(self.nouns_for[call.verb], self.noun_ids[call.arg] + self.close_ids)
        follow(self.call_trie(len(plan), max_calls), self.end_ids)
        return out


@dataclass(frozen=True)
class Decoded:
    """What constrained decoding produced and what it cost."""

    plan: Plan
    tokens: int
    forwards: int
    drafted: int = 0
    accepted: int = 0

    @property
    def text(self) -> str:
        return format_plan(self.plan)


Feed = Callable[[Sequence[int], int], torch.Tensor]
Score = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
MAX_DRAFT_MISSES = 2


class _Walk:
    """Where decoding stands in the two-state machine: the trie node, the verb being written, the calls so far."""

    def __init__(self, codec: SkillCodec, max_calls: int) -> None:
        self.codec = codec
        self.max_calls = max_calls
        self.calls: list[SkillCall] = []
        self.verb: Verb | None = None
        self.node = codec.call_trie(0, max_calls)
        self.done = False

    @property
    def at_call_start(self) -> bool:
        return self.verb is None and self.node is self.codec.call_trie(len(self.calls), self.max_calls)

    def advance(self, token: int) -> SkillCall | None:
        """Take ``token``; the call it completes, if any."""
        self.node = self.node.children[token]
        if not self.node.is_leaf:
            return None
        value = self.node.value
        if self.verb is None:
            if value is END:
                self.done = True
                return None
            self.verb = value
            self.node = self.codec.nouns_for[value]
            return None
        call = SkillCall(self.verb, value)
        self.calls.append(call)
        self.verb = None
        self.node = self.codec.call_trie(len(self.calls), self.max_calls)
        return call


def decode_plan(
    codec: SkillCodec,
    feed: Feed,
    score: Score,
    prompt_ids: Sequence[int],
    max_calls: int = DEFAULT_MAX_CALLS,
    *,
    draft: Sequence[SkillCall] = (),
    crop: Callable[[int], None] | None = None,
) -> Decoded:
    """Greedy constrained decoding of one plan after ``prompt_ids``.

    ``feed(tokens, keep)`` runs tokens through the model (appending them to its
    cache) and returns the hidden states of the last ``keep`` positions;
    ``score(hidden, allowed_ids)`` gives the logits of the allowed ids. Tokens are
    buffered until a decision needs the model, so the prompt and every forced
    run cost one forward pass together.

    ``draft`` is a guess of the plan (e.g. a retrieved example's plan with this
    instruction's nouns). At the start of a call, the draft's remaining calls
    are fed in the same forward pass and accepted decision by decision while the
    model's greedy choice agrees; at the first disagreement the model's token is
    taken and ``crop(n)`` drops the ``n`` unverified draft tokens from the cache.
    The result is the plan plain greedy decoding writes (up to floating-point
    rounding of batched versus token-by-token passes), with fewer forward
    passes: a right draft costs one.
    """
    if max_calls < 1:
        raise ValueError(f"max_calls must be at least 1, got {max_calls}")
    if not prompt_ids:
        raise ValueError("decoding needs a non-empty prompt")
    if draft and crop is None:
        raise ValueError("decoding with a draft needs crop() to undo rejected draft tokens")
    return _Decoding(codec, feed, score, list(prompt_ids), max_calls, draft, crop).run()


class _Decoding:
    """One greedy constrained decoding (`decode_plan`): the walk through the tries, the tokens
    waiting for the model's next pass, the draft's noun substitutions and the counts reported."""

    def __init__(self, codec: SkillCodec, feed: Feed, score: Score, pending: list[int], max_calls: int,
                 draft: Sequence[SkillCall], crop: Callable[[int], None] | None) -> None:
        self.codec, self.feed, self.score = codec, feed, score
        self.max_calls, self.draft, self.crop = max_calls, draft, crop
        self.walk = _Walk(codec, max_calls)
        self.pending = pending
        self.tokens = self.forwards = self.drafted = self.accepted = self.misses = 0
        self.substitutes: dict[str, str] = {}

    def run(self) -> Decoded:
        walk = self.walk
        while not walk.done:
            drafting = (self.draft and self.misses < MAX_DRAFT_MISSES and walk.at_call_start
                        and len(walk.calls) < len(self.draft))
            if drafting and self._speculate():
                continue
            node = walk.node
            if len(node.children) == 1:
                token = next(iter(node.children))
            else:
                hidden = self.feed(self.pending, 1)[0]
                self.forwards += 1
                self.pending = []
                token = self._choose(node, hidden)
            self.pending.append(token)
            self._take(token)
        return Decoded(Plan(tuple(walk.calls)), self.tokens, self.forwards, self.drafted, self.accepted)

    def _choose(self, node: TrieNode, hidden: torch.Tensor) -> int:
        allowed = node.child_ids
        return int(allowed[int(torch.argmax(self.score(hidden, allowed)))])

    def _take(self, token: int) -> None:
        self.tokens += 1
        index = len(self.walk.calls)
        call = self.walk.advance(token)
        if call is not None and index < len(self.draft) and self.draft[index].arg != call.arg:
            self.substitutes[self.draft[index].arg] = call.arg

    def _speculate(self) -> bool:
        """Verify the draft's remaining calls in one pass; False when there is nothing to draft."""
        walk = self.walk
        rest = [SkillCall(c.verb, self.substitutes.get(c.arg, c.arg))
                for c in self.draft[len(walk.calls) : self.max_calls]]
        guess = self.codec.draft_ids(rest, len(walk.calls), self.max_calls)
        if not guess:
            return False
        hidden = self.feed(self.pending + guess, len(guess) + 1)
        self.forwards += 1
        self.drafted += len(guess)
        self.pending = []
        for j, token in enumerate(guess):
            node = walk.node
            if len(node.children) > 1:
                chosen = self._choose(node, hidden[j])
                if chosen != token:
                    self.crop(len(guess) - j)
                    self.misses += 1
                    self.pending = [chosen]
                    self._take(chosen)
                    return True
            self.accepted += 1
            self._take(token)
            if walk.done:
                return True
        self.pending = []
        return True
