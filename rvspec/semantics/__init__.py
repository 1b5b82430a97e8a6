"""The language's plain reference semantics, the oracles generated monitors are tested
against: past-time and first-order formulas (`reference`), missions as regular expressions
(`regex_reference`), and the Glushkov position automaton of a mission (`glushkov`), which code
generation also uses."""
