"""The TR language's grammar (``tr.lark``) and the parser that turns source
text into ``trlang.ast`` nodes."""

from trlang.grammar.parser import KEYWORDS, parse_guard, parse_program, parse_term

__all__ = ["KEYWORDS", "parse_guard", "parse_program", "parse_term"]
