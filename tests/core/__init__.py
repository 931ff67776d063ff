"""Tests of addon/core (numpy only, no bpy), laid out like addon/core."""
