"""Bone pairing by name (addon.core.mirror): Blender's flip_name rule, hand-written expectations on many
real naming schemes, the extensions (namespaces, inner side words, CMU's LHipJoint), and maps."""
import pytest

from addon.core.errors import InputError
from addon.core.edits.mirror import MirrorOptions
from addon.core.mirror import blender_flip_name, flip_name, looks_sided, pair_bones

# (name, its partner as Blender's flip_name gives it): Rigify, Mixamo without namespace, CMU, UE, Daz.
BLENDER = [("Arm.L", "Arm.R"), ("Arm.R", "Arm.L"), ("arm_l", "arm_r"), ("Arm-L", "Arm-R"), ("Arm.l", "Arm.r"),
           ("Arm L", "Arm R"), ("L.Arm", "R.Arm"), ("L_Arm", "R_Arm"), ("l_arm", "r_arm"), ("r-arm", "l-arm"),
           ("LeftArm", "RightArm"), ("RightUpLeg", "LeftUpLeg"), ("leftHand", "rightHand"),
           ("hand_left", "hand_right"), ("Hand_Left", "Hand_Right"), ("LEFTARM", "RIGHTARM"), ("ArmLeft", "ArmRight"),
           ("thigh.L.002", "thigh.R.002"), ("DEF-thigh.L", "DEF-thigh.R"), ("ORG-hand.R", "ORG-hand.L"),
           ("Arm_L.001", "Arm_R.001"), ("upperarm_l", "upperarm_r"), ("lCollar", "lCollar"),
           ("LeftHandThumb1", "RightHandThumb1"), ("Leftover", "Rightover"), ("Bright", "Bleft"),
           ("Spine", "Spine"), ("Hips", "Hips"), ("Arm.L001", "Arm.L001"), ("Left", "Left"), (".L", ".L"),
           ("L", "L"), ("L.001", "L.001"), ("Hand_L_end", "Hand_L_end"), ("mixamorig:LeftArm", "mixamorig:LeftArm")]


@pytest.mark.parametrize("name,partner", BLENDER)
def test_blender_rule(name, partner):
    assert blender_flip_name(name) == partner


def test_strip_digits():
    assert blender_flip_name("thigh.L.002", strip_digits=True) == "thigh.R"
    assert blender_flip_name("L.001", strip_digits=True) == "L"


@pytest.mark.parametrize("name,partner", [("mixamorig:LeftArm", "mixamorig:RightArm"),
                                          ("mixamorig:RightHandIndex1", "mixamorig:LeftHandIndex1"),
                                          ("Bip01_L_Thigh", "Bip01_R_Thigh"), ("CC_Base_L_Thigh", "CC_Base_R_Thigh"),
                                          ("Hand_L_end", "Hand_R_end"), ("hand.l.end", "hand.r.end"),
                                          ("Arm.L", "Arm.R"), ("Spine", "Spine"), ("rig:Hips", "rig:Hips")])
def test_flip_name_extends_blenders(name, partner):
    assert flip_name(name) == partner and flip_name(partner) == name


@pytest.mark.parametrize("name,sided", [("Arm.L", True), ("LeftArm", True), ("ArmLeft", True), ("hand_left", True),
                                        ("Leftover", False), ("Bright", False), ("Alright", False),
                                        ("Spine", False), ("mixamorig:LeftFoot", True), ("Bip01_L_Thigh", True)])
def test_looks_sided(name, sided):
    assert looks_sided(name) is sided


def test_cmu_names_pair_and_centre():
    names = ["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "RHipJoint", "RightUpLeg", "RightLeg", "LowerBack",
             "Spine", "LThumb", "RThumb", "Head"]
    p = pair_bones(names)
    assert p.pairs == (("LHipJoint", "RHipJoint"), ("LeftUpLeg", "RightUpLeg"), ("LeftLeg", "RightLeg"),
                       ("LThumb", "RThumb"))
    assert p.centre == ("Hips", "LowerBack", "Spine", "Head") and p.unpaired == ()


def test_right_first_names_still_pair_left_to_right():
    assert pair_bones(["hand.R", "hand.L"]).pairs == (("hand.L", "hand.R"),)


def test_unpaired_side_bones_are_listed():
    p = pair_bones(["Hips", "Arm.L", "Arm.R", "Ear.L", "Leftover", "mixamorig:LeftEye"])
    assert p.pairs == (("Arm.L", "Arm.R"),)
    assert p.unpaired == ("Ear.L", "mixamorig:LeftEye")
    assert p.centre == ("Hips", "Ear.L", "Leftover", "mixamorig:LeftEye")


def test_a_map_extends_and_overrides():
    names = ["Hips", "Arm.L", "Arm.R", "EyeA", "EyeB", "Hand.L", "Hand.R"]
    p = pair_bones(names, "EyeA:EyeB,Hand.L:Hand.L,Hand.R:Hand.R")
    assert p.pairs == (("Arm.L", "Arm.R"), ("EyeA", "EyeB"))
    assert p.centre == ("Hips", "Hand.L", "Hand.R")


def test_a_map_of_namespaced_names_splits_where_both_halves_are_bones():
    names = ["mixamorig:Hips", "mixamorig:Eye1", "mixamorig:Eye2"]
    assert pair_bones(names, "mixamorig:Eye1:mixamorig:Eye2").pairs == (("mixamorig:Eye1", "mixamorig:Eye2"),)


@pytest.mark.parametrize("text,message", [("Foo:Arm.R", "no bone named 'Foo'"), ("Arm.L:Nope", "no bone named 'Nope'"),
                                          ("Arm.L", "expects auto or LEFT:RIGHT"), (":Arm.R", "expects auto"),
                                          ("Arm.L:Arm.R,Arm.L:Hips", "'Arm.L' is paired twice")])
def test_bad_maps(text, message):
    with pytest.raises(InputError, match=message):
        pair_bones(["Hips", "Arm.L", "Arm.R"], text)


def test_options_check_the_map_form_and_axis():
    assert MirrorOptions(bone_map=" auto ").validate().axis == "x"
    with pytest.raises(InputError, match="expects auto or LEFT:RIGHT"):
        MirrorOptions(bone_map="A:B,C").validate()
    with pytest.raises(InputError, match="Axis must be one of x, y, z"):
        MirrorOptions(axis="w").validate()
