"""Compiler passes between the parsed IR and code generation, one per module."""
