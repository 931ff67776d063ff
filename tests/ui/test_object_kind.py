"""The ``object`` option kind: a name in a string property, drawn with the file's objects as suggestions
(so a point X,Y,Z or FILE:OBJECT can still be typed), read back as typed."""
import pytest


class Recorder:
    def __init__(self):
        self.calls = []

    def prop_search(self, *args, **kwargs):
        self.calls.append((args, kwargs))


@pytest.mark.parametrize("edit, name", [("reach", "target"), ("terrain", "ground")])
def test_object_fields_suggest_the_files_objects(bpy, addon, edit, name):
    from addon.blender.edits import edit_named
    from addon.core.options import field
    from addon.ui.kinds import UiObject, ui_kind
    f = field(edit_named(edit).options, name)
    assert f.spec.kind == "object" and isinstance(ui_kind(f), UiObject)

    class Owner:
        pass
    owner = Owner()
    setattr(owner, name, "0.5,-0.3,1.2")
    layout = Recorder()
    ui_kind(f).draw(layout, owner, f, True, None)
    assert layout.calls == [((owner, name, bpy.data, "objects"), {"results_are_suggestions": True})]
    assert ui_kind(f).value(f, owner) == "0.5,-0.3,1.2"
    # The keyword is Blender's own (4.2 to 5.0): a real layout would refuse an unknown one.
    params = [p.identifier for p in bpy.types.UILayout.bl_rna.functions["prop_search"].parameters]
    assert "results_are_suggestions" in params
