"""addon.blender.compat on 4.2 (legacy F-curves) and 4.4+ (slots, layers, channelbags).

Every check goes through Blender itself: what the shim builds must play
(``scene.frame_set`` then the pose bone's values), and what it finds must be what
Blender evaluates or selects.
"""
import pytest

from tests.builders import edit_armature, humanoid_bones, key_curve

BONES = humanoid_bones()[:3]  # Hips > Spine > Spine1


def _compat():
    from addon.blender import compat
    return compat


def _needs_slots(reason="action slots exist from Blender 4.4 on"):
    if not _compat().HAS_SLOTS:
        pytest.skip(reason)


def _rig(bpy, name):
    return edit_armature(bpy, name, BONES)


def _key_location_x(bpy, container, ob, bone, value):
    """A constant ``value`` on the bone's location X (two keys, so it is a real curve)."""
    path = ob.pose.bones[bone].path_from_id("location")
    return key_curve(bpy, container, ob, path, 0, bone, [1, 11], [value, value])


def _location_x_at(bpy, ob, frame, bone="Hips"):
    bpy.context.scene.frame_set(frame)
    return ob.pose.bones[bone].location[0]


def _second_slot(action, ob):
    """A new object slot for ``ob`` in ``action`` and its channelbag (4.4+), through Blender's API."""
    slot = action.slots.new(id_type="OBJECT", name=ob.name)
    strip = action.layers[0].strips[0]
    return slot, strip.channelbag(slot, ensure=True)


# ---------------------------------------------------------------------------------------------
# new_action_for + new_fcurve


def test_new_action_and_fcurves_play_in_blender(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    action, container = compat.new_action_for(ob, "Made")
    assert ob.animation_data.action == action and action.name == "Made"
    hips, spine, spine1 = (ob.pose.bones[n] for n in ("Hips", "Spine", "Spine1"))
    for i, (a, b) in enumerate([(0.0, 2.0), (1.0, -1.0), (0.5, 0.5)]):
        key_curve(bpy, container, ob, hips.path_from_id("location"), i, "Hips", [1, 11], [a, b])
    spine.rotation_mode = "QUATERNION"
    for i, v in enumerate((0.5, 0.5, -0.5, 0.5)):
        key_curve(bpy, container, ob, spine.path_from_id("rotation_quaternion"), i, "Spine", [1, 11], [v, v])
    spine1.rotation_mode = "XYZ"
    key_curve(bpy, container, ob, spine1.path_from_id("rotation_euler"), 2, "Spine1", [1, 5], [0.0, 0.8])
    key_curve(bpy, container, ob, spine1.path_from_id("scale"), 1, "Spine1", [1, 5], [1.0, 3.0])

    bpy.context.scene.frame_set(6)  # halfway between the location keys, past the Spine1 keys
    assert tuple(hips.location) == pytest.approx((1.0, 0.0, 0.5), abs=1e-6)
    assert tuple(spine.rotation_quaternion) == pytest.approx((0.5, 0.5, -0.5, 0.5), abs=1e-6)
    assert tuple(spine1.rotation_euler) == pytest.approx((0.0, 0.0, 0.8), abs=1e-6)
    assert tuple(spine1.scale) == pytest.approx((1.0, 3.0, 1.0), abs=1e-6)
    bpy.context.scene.frame_set(1)
    assert tuple(hips.location) == pytest.approx((0.0, 1.0, 0.5), abs=1e-6)
    assert spine1.rotation_euler[2] == pytest.approx(0.0, abs=1e-6)


def test_new_action_replaces_the_objects_current_action(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    first, bag1 = compat.new_action_for(ob, "First")
    _key_location_x(bpy, bag1, ob, "Hips", 1.0)
    assert _location_x_at(bpy, ob, 3) == pytest.approx(1.0)
    second, bag2 = compat.new_action_for(ob, "Second")
    _key_location_x(bpy, bag2, ob, "Hips", 7.0)
    assert second != first and ob.animation_data.action == second
    assert _location_x_at(bpy, ob, 4) == pytest.approx(7.0)


def test_new_action_container_is_the_assigned_slots_channelbag(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    action, container = compat.new_action_for(ob, "Made")
    if compat.HAS_SLOTS:
        slot = ob.animation_data.action_slot
        assert slot is not None and slot.target_id_type == "OBJECT"
        assert container.slot == slot
        assert [s.identifier for s in action.slots] == ["OBRig"]
    else:
        assert container == action


def test_fcurve_groups_are_named_after_the_bone(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    action, container = compat.new_action_for(ob, "Made")
    curves = {}
    for bone in ("Hips", "Spine"):
        path = ob.pose.bones[bone].path_from_id("location")
        curves[bone] = [compat.new_fcurve(container, path, i, bone) for i in range(3)]
    assert sorted(g.name for g in container.groups) == ["Hips", "Spine"]  # one group per bone, reused
    for bone, fcs in curves.items():
        group = container.groups[bone]
        for fc in fcs:
            assert fc.group == group and fc.group.name == bone
        assert {(fc.data_path, fc.array_index) for fc in group.channels} == {
            (fc.data_path, fc.array_index) for fc in fcs}


class _NoGroupParameter:
    """A container whose ``fcurves.new`` takes no group (as on 4.4/4.5), around a real one."""

    class _FCurves:
        def __init__(self, real):
            self._real = real
            new = real.rna_type.functions["new"]
            params = {p.identifier: p for p in new.parameters
                      if p.identifier not in ("group_name", "action_group")}
            self.rna_type = type("Rna", (), {"functions": {"new": type("Fn", (), {"parameters": params})}})
            self.calls = []

        def new(self, data_path, index=0):
            self.calls.append((data_path, index))
            return self._real.new(data_path, index=index)

    def __init__(self, real):
        self.fcurves = self._FCurves(real.fcurves)
        self.groups = real.groups


def test_fcurve_groups_without_a_group_parameter(bpy):
    """The 4.4/4.5 path (no ``group_name`` on ``fcurves.new``): groups made, then reused, and it plays."""
    compat = _compat()
    ob = _rig(bpy, "Rig")
    action, real = compat.new_action_for(ob, "Made")
    container = _NoGroupParameter(real)
    path = ob.pose.bones["Spine"].path_from_id("location")
    fcs = [compat.new_fcurve(container, path, i, "Spine") for i in range(3)]
    assert len(container.fcurves.calls) == 3  # the fallback ran
    assert [g.name for g in real.groups] == ["Spine"]
    assert all(fc.group == real.groups["Spine"] for fc in fcs)
    for fc, v in zip(fcs, (0.1, 0.2, 0.3)):
        fc.keyframe_points.insert(1, v)
    bpy.context.scene.frame_set(3)
    assert tuple(ob.pose.bones["Spine"].location) == pytest.approx((0.1, 0.2, 0.3))


def test_escaped_bone_names_get_curves_and_groups_that_play(bpy):
    """A quote in a bone name: the data path is escaped, the group keeps the plain name."""
    compat = _compat()
    name = 'arm "L"'
    ob = edit_armature(bpy, "Rig", [(name, None, (0, 0, 0), (0, 0, 1), 0, False)])
    action, container = compat.new_action_for(ob, "Made")
    fc = _key_location_x(bpy, container, ob, name, 0.25)
    assert fc.group.name == name
    assert _location_x_at(bpy, ob, 2, bone=name) == pytest.approx(0.25)


# ---------------------------------------------------------------------------------------------
# channels_for / slot_for / assign_action


def test_channels_for_is_what_the_object_plays(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    action, container = compat.new_action_for(ob, "Made")
    fc = _key_location_x(bpy, container, ob, "Hips", 3.0)
    found = compat.channels_for(ob, action)
    if compat.HAS_SLOTS:
        assert found.slot == ob.animation_data.action_slot
    else:
        assert found == action
    assert [(f.data_path, f.array_index) for f in found.fcurves] == [(fc.data_path, fc.array_index)]
    # Editing the found curve changes what Blender plays.
    found.fcurves[0].keyframe_points[0].co.y = 5.0
    found.fcurves[0].keyframe_points[1].co.y = 5.0
    found.fcurves[0].update()
    assert _location_x_at(bpy, ob, 6) == pytest.approx(5.0)


def test_channels_for_picks_each_objects_own_slot(bpy):
    _needs_slots()
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag_a = compat.new_action_for(a, "Shared")
    _key_location_x(bpy, bag_a, a, "Hips", 1.0)
    slot_b, bag_b = _second_slot(action, b)
    _key_location_x(bpy, bag_b, b, "Hips", 2.0)
    key_curve(bpy, bag_b, b, b.pose.bones["Spine"].path_from_id("scale"), 2, "Spine", [1, 2], [1, 1])
    compat.assign_action(b, action)
    assert compat.channels_for(a, action).slot == a.animation_data.action_slot
    assert compat.channels_for(b, action).slot == slot_b == b.animation_data.action_slot
    assert len(compat.channels_for(a, action).fcurves) == 1
    assert len(compat.channels_for(b, action).fcurves) == 2
    # What Blender plays agrees.
    bpy.context.scene.frame_set(4)
    assert (a.pose.bones["Hips"].location[0], b.pose.bones["Hips"].location[0]) == pytest.approx((1.0, 2.0))


def test_channels_for_is_none_when_the_only_slot_is_another_objects(bpy):
    _needs_slots("4.2 actions have no slots: every user of an action plays all its F-curves")
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag = compat.new_action_for(a, "OnlyA")
    _key_location_x(bpy, bag, a, "Hips", 1.5)
    b.animation_data_create().action = action  # Blender assigns no slot: OBA is not B's
    assert b.animation_data.action_slot is None
    assert compat.channels_for(b, action) is None
    bpy.context.scene.frame_set(5)
    assert a.pose.bones["Hips"].location[0] == pytest.approx(1.5)
    assert b.pose.bones["Hips"].location[0] == 0.0  # Blender agrees: B is not animated


def test_assign_action_makes_another_object_play_an_action(bpy):
    """An action made for A, given to B (4.4+: the only object slot is assigned, or B would not move)."""
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag = compat.new_action_for(a, "ForA")
    _key_location_x(bpy, bag, a, "Hips", 0.75)
    compat.assign_action(b, action)
    assert b.animation_data.action == action
    assert _location_x_at(bpy, b, 3) == pytest.approx(0.75)
    assert len(compat.channels_for(b, action).fcurves) == 1


def test_assign_action_picks_the_right_of_two_object_slots(bpy):
    _needs_slots()
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag_a = compat.new_action_for(a, "Two")
    _key_location_x(bpy, bag_a, a, "Hips", 1.0)
    slot_b, bag_b = _second_slot(action, b)
    _key_location_x(bpy, bag_b, b, "Hips", 2.0)
    a.animation_data.action = None

    compat.assign_action(b, action)  # by name: OBB
    assert b.animation_data.action_slot == slot_b
    compat.assign_action(a, action)  # by name: OBA (not the first-made slot by accident: see B)
    assert a.animation_data.action_slot.identifier == "OBA"
    c, d = _rig(bpy, "C"), _rig(bpy, "D")
    compat.assign_action(c, action, slot_identifier="OBB")
    compat.assign_action(d, action, slot_identifier="OBA")
    bpy.context.scene.frame_set(5)
    got = [ob.pose.bones["Hips"].location[0] for ob in (a, b, c, d)]
    assert got == pytest.approx([1.0, 2.0, 2.0, 1.0])

    # An explicit identifier also moves an object off the slot Blender picked for it.
    compat.assign_action(b, action, slot_identifier="OBA")
    assert b.animation_data.action_slot.identifier == "OBA"
    assert _location_x_at(bpy, b, 6) == pytest.approx(1.0)


def test_assign_action_with_no_matching_slot_still_animates(bpy):
    """Neither slot is the object's: it gets one of them rather than silently not moving."""
    _needs_slots()
    compat = _compat()
    a, b, e = _rig(bpy, "A"), _rig(bpy, "B"), _rig(bpy, "E")
    action, bag_a = compat.new_action_for(a, "Two")
    _key_location_x(bpy, bag_a, a, "Hips", 1.0)
    _, bag_b = _second_slot(action, b)
    _key_location_x(bpy, bag_b, b, "Hips", 2.0)
    compat.assign_action(e, action)
    assert e.animation_data.action_slot is not None
    assert _location_x_at(bpy, e, 4) in (pytest.approx(1.0), pytest.approx(2.0))


def test_slot_for_agrees_with_blenders_own_pick(bpy):
    """Unassigned objects: slot_for names the slot Blender picks when the action is assigned."""
    _needs_slots()
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, _ = compat.new_action_for(a, "Two")
    slot_b, _ = _second_slot(action, b)
    slot_a = action.slots["OBA"]
    assert compat.slot_for(a, action) == slot_a  # assigned
    # B by name, E by the slot it used last.
    e = _rig(bpy, "E")
    ad = e.animation_data_create()
    ad.action, ad.action_slot = action, slot_a
    ad.action = None
    assert ad.last_slot_identifier == "OBA"
    predicted = {ob.name: compat.slot_for(ob, action) for ob in (b, e)}
    assert predicted == {"B": slot_b, "E": slot_a}
    for ob in (b, e):
        ob.animation_data_create().action = action
        assert ob.animation_data.action_slot == predicted[ob.name]


def test_slot_for_without_a_match(bpy):
    _needs_slots()
    compat = _compat()
    a, b, f = _rig(bpy, "A"), _rig(bpy, "B"), _rig(bpy, "F")
    one, _ = compat.new_action_for(a, "One")
    assert compat.slot_for(f, one) == one.slots["OBA"]  # the only object slot
    two, _ = compat.new_action_for(a, "Two")
    _second_slot(two, b)
    assert compat.slot_for(f, two) is None  # two candidates, neither F's
    mat = bpy.data.actions.new("MaterialOnly")
    mat.slots.new(id_type="MATERIAL", name="Skin")
    assert compat.slot_for(f, mat) is None  # not an object slot
    # An object that has the action but no slot: its (missing) slot, not a guess.
    f.animation_data_create().action = one
    assert f.animation_data.action_slot is None and compat.slot_for(f, one) is None


def test_slot_identifier_and_slot_names(bpy):
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    assert compat.slot_identifier(a) is None  # no animation data
    action, _ = compat.new_action_for(a, "Made")
    if not compat.HAS_SLOTS:
        assert compat.slot_identifier(a) is None and compat.slot_names(action) == []
        return
    assert compat.slot_identifier(a) == "OBA"
    _second_slot(action, b)
    assert compat.slot_names(action) == ["OBA", "OBB"]
    b.animation_data_create().action = action
    assert compat.slot_identifier(b) == "OBB"


# ---------------------------------------------------------------------------------------------
# all_fcurves


def test_all_fcurves_counts_every_curve(bpy):
    compat = _compat()
    a = _rig(bpy, "A")
    empty = bpy.data.actions.new("Empty")
    assert compat.all_fcurves(empty) == []
    action, bag = compat.new_action_for(a, "Made")
    made = [_key_location_x(bpy, bag, a, "Hips", 1.0),
            key_curve(bpy, bag, a, a.pose.bones["Spine"].path_from_id("scale"), 1, "Spine", [1, 2], [1, 2])]
    got = compat.all_fcurves(action)
    assert sorted((f.data_path, f.array_index) for f in got) == sorted(
        (f.data_path, f.array_index) for f in made)


def test_all_fcurves_counts_across_slots(bpy):
    _needs_slots("4.2 actions have one flat list of F-curves (see test_all_fcurves_counts_every_curve)")
    compat = _compat()
    a, b = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag_a = compat.new_action_for(a, "Two")
    for i in range(3):
        key_curve(bpy, bag_a, a, a.pose.bones["Hips"].path_from_id("location"), i, "Hips", [1, 2], [0, 1])
    _, bag_b = _second_slot(action, b)
    for i in range(4):
        key_curve(bpy, bag_b, b, b.pose.bones["Spine"].path_from_id("rotation_quaternion"), i, "Spine",
                  [1, 2], [1, 0])
    assert len(compat.all_fcurves(action)) == 7
    assert len(compat.channels_for(a, action).fcurves) == 3  # one object's share only


# ---------------------------------------------------------------------------------------------
# selection


def _pose_mode(bpy, ob):
    bpy.context.view_layer.objects.active = ob
    return bpy.context.temp_override(active_object=ob, object=ob, selected_objects=[ob])


def test_select_pose_bone_is_what_pose_mode_sees(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    pbs = ob.pose.bones
    for pb in pbs:
        compat.select_pose_bone(pb, pb.name in ("Hips", "Spine1"))
    assert [compat.is_pose_bone_selected(pb) for pb in pbs] == [True, False, True]
    with _pose_mode(bpy, ob):
        bpy.ops.object.mode_set(mode="POSE")
        try:
            assert sorted(pb.name for pb in bpy.context.selected_pose_bones) == ["Hips", "Spine1"]
            compat.select_pose_bone(pbs["Hips"], False)
            assert [pb.name for pb in bpy.context.selected_pose_bones] == ["Spine1"]
            # And Blender's own selection reads back.
            bpy.ops.pose.select_all(action="SELECT")
            assert all(compat.is_pose_bone_selected(pb) for pb in pbs)
            bpy.ops.pose.select_all(action="DESELECT")
            assert not any(compat.is_pose_bone_selected(pb) for pb in pbs)
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")


def test_select_pose_bone_defaults_to_selecting(bpy):
    compat = _compat()
    ob = _rig(bpy, "Rig")
    pb = ob.pose.bones["Spine"]
    compat.select_pose_bone(pb, False)
    assert not compat.is_pose_bone_selected(pb)
    compat.select_pose_bone(pb)
    assert compat.is_pose_bone_selected(pb)


# ---------------------------------------------------------------------------------------------
# the 4.4/4.5 fallbacks, against Blender's own helpers where it has them


def test_channelbag_fallbacks_agree_with_anim_utils(bpy):
    _needs_slots()
    from bpy_extras import anim_utils
    compat = _compat()
    a, _ = _rig(bpy, "A"), _rig(bpy, "B")
    action, bag_a = compat.new_action_for(a, "Two")
    slot_b = action.slots.new(id_type="OBJECT", name="B")
    made = compat._ensure_channelbag_for_slot(action, slot_b)
    assert made.slot == slot_b and len(action.layers) == 1 and len(action.layers[0].strips) == 1
    assert compat._ensure_channelbag_for_slot(action, slot_b) == made  # found again, not a second one
    for slot, bag in ((action.slots["OBA"], bag_a), (slot_b, made)):
        assert compat._channelbag_for_slot(action, slot) == bag
        if hasattr(anim_utils, "action_get_channelbag_for_slot"):
            assert anim_utils.action_get_channelbag_for_slot(action, slot) == bag
    lonely = action.slots.new(id_type="OBJECT", name="NoBag")
    assert compat._channelbag_for_slot(action, lonely) is None
    # A fresh action: the fallback makes the layer and strip itself.
    fresh = bpy.data.actions.new("Fresh")
    slot = fresh.slots.new(id_type="OBJECT", name="A")
    bag = compat._ensure_channelbag_for_slot(fresh, slot)
    assert bag.slot == slot and len(fresh.layers) == 1 and fresh.layers[0].strips[0].type == "KEYFRAME"
