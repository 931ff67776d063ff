"""The sidebar's frame rate: Blender's presets and Custom, read from and written to the number."""


def test_the_rate_menu_reads_and_sets_the_number(bpy, addon):
    s = bpy.context.scene.motion_toolkit.resample
    assert (s.fps, s.fps_preset) == (30.0, "30")             # the default shows as the preset, not "30.000"
    s.fps_preset = "29.97"
    assert abs(s.fps - 29.97) < 1e-5
    s.fps = 48.0
    assert s.fps_preset == "CUSTOM"                          # no preset: Custom, the number shown
    s.fps_preset = "120"
    assert s.fps == 120.0
    s.fps_preset = "CUSTOM"                                  # chosen while the number is a preset: it stays
    assert s.fps_preset == "CUSTOM" and s.fps == 120.0
    s.fps_preset = "24"
    assert (s.fps, s.fps_preset) == (24.0, "24")
    assert "fps_preset" not in bpy.ops.motion.resample.get_rna_type().properties.keys()   # operators: the number
