"""Tests of addon/core/edits."""
