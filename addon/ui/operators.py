"""One thin operator per edit of the registry: a cheap poll that says why, then the edit, then a report.

Each operator class is made from its ``Edit`` entry (``addon.blender.edits.EDITS``):
its properties from the options declaration (``ui.props``), its redo panel draws
the options that apply, and ``execute`` runs the same code path as the CLI.

* From a menu or F3 (``invoke``) the operator opens a dialog prefilled from the
  sidebar's settings and the armature's picked actions, with the values that follow
  the clip (range, frame, duration) where neither set them; the sidebar's button runs
  it directly with the settings it passes.
* Run from the sidebar or a dialog, the edit goes in steps (``Edit.steps``), one per
  event-loop turn, with progress in the status bar and a wait cursor; Esc between steps
  stops it before anything is written. Scripts, the redo panel and background runs get
  the whole edit in one call.
* The poll only needs an armature in Object or Pose mode: the operator cannot see its
  properties there, so an action picked in the panel or dialog counts, and a missing
  action or an edit that would change nothing is refused in ``execute`` with a report.
* A button's tooltip (``description``) says what it will do and, from the sidebar, why
  it is greyed out.
"""
from __future__ import annotations

import json
from collections.abc import Collection
from typing import TYPE_CHECKING, Any

import bpy
from bpy.props import BoolProperty

from ..blender import files, write
from ..blender.armature import edit_problem
from ..blender.bones import selected_bones
from ..blender.edits import EDITS, Edit, EditContext, EditResult
from ..core.errors import InputError
from ..core.options import Field, Options, applies, fields
from . import props, sources
from .settings import remember_result
from .kinds import ui_kind

# The wait between an interactive edit's steps (one per event-loop turn: Esc is read between them).
STEP_SECONDS = 0.01

def shown_in_ui(current: Options | None, f: Field) -> bool:
    """Whether the UI draws field ``f`` for ``current`` (all when None)."""
    if current is None:
        return True
    return applies(current, f) and (f.spec.drawn is None or bool(f.spec.drawn(current)))


def armature_poll(cls: type[bpy.types.Operator], context: bpy.types.Context) -> bool:
    """An armature is active, in Object or Pose mode; else says why."""
    why = context_problem(context)
    if why is not None:
        cls.poll_message_set(why)
        return False
    return True


def context_problem(context: bpy.types.Context) -> str | None:
    """Why no edit can run in this context (no armature, wrong mode), or None."""
    ob = context.object
    if ob is None or ob.type != "ARMATURE":
        return "Select an armature (the active object is not one)"
    if context.mode not in ("OBJECT", "POSE"):
        return "Switch to Object or Pose mode"
    why = edit_problem(ob)      # linked from a library, or in NLA tweak mode: the result would not stick
    return sources.capitalised(why) if why is not None else None


def ordered_fields(options_type: type[Options]) -> tuple[Field, ...]:
    """Fields in the order the sidebar, dialogs and redo panels draw them: actions first."""
    fs = fields(options_type)
    return tuple(f for f in fs if f.kind.holds_action) + tuple(f for f in fs if not f.kind.holds_action)


def split_fields(edit: Edit) -> tuple[tuple[Field, ...], tuple[Field, ...]]:
    """(main fields, rarer fields) in drawing order."""
    fs = ordered_fields(edit.options)
    return tuple(f for f in fs if not f.spec.advanced), tuple(f for f in fs if f.spec.advanced)


def button_description(edit: Edit, properties: Any) -> str:
    """What the button will do with these properties (the tooltip's first line: the edit's summary)."""
    try:
        options = props.options_from(edit.options, properties, validate=False)
    except InputError:
        options = None
    return edit.spec.summarise(options)


def selection_fields(edit: Edit) -> tuple[Field, ...]:
    """The fields that, left empty, mean the selected bones."""
    return tuple(f for f in fields(edit.options) if f.spec.from_selection)


# The mixins' attributes (layout, report, properties, ...) are the Operator's: to the type checker it is
# their base (bpy is Any to it), at run time the generated classes add bpy.types.Operator.
_Operator: Any = bpy.types.Operator if TYPE_CHECKING else object


class MotionOperator(_Operator):
    """The behaviour every edit operator shares; ``edit`` is set on each generated class."""
    bl_options = {"REGISTER", "UNDO"}
    edit: Edit

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return armature_poll(cls, context)

    @classmethod
    def description(cls, context: bpy.types.Context, properties: Any) -> str:
        if not getattr(properties, "from_panel", False):
            return cls.edit.description     # a menu entry or F3: the dialog shows the settings
        text = button_description(cls.edit, properties)
        if context_problem(context) is not None:
            return text
        try:
            options = props.options_from(cls.edit.options, properties)
            why = sources.problem(cls.edit, options, context.object, context.scene)
        except InputError as exc:
            why = sources.capitalised(str(exc))
        return text if why is None else f"{text}\n\nDisabled: {why}"

    def invoke(self, context: bpy.types.Context, event: Any) -> set[str]:
        """From the sidebar's button: the edit with the settings it passes, in steps (Esc stops it).
        From a menu or F3: a dialog prefilled from the sidebar and the clip, then the same."""
        self._interactive = True        # execute runs the edit in steps (the dialog's OK keeps this instance)
        if self.from_panel:
            return self.execute(context)
        self.prefill(context)
        return context.window_manager.invoke_props_dialog(self, width=340,
                                                          confirm_text=self.edit.button or self.edit.label)

    def prefill(self, context: bpy.types.Context) -> None:
        """Set the properties the caller did not: from the sidebar's settings, then from the clip."""
        ob, scene = context.object, context.scene
        names = [n for f in fields(self.edit.options) if props.in_owner(f, False) for n in props.prop_names(f)]
        unset = {n for n in names if not self.properties.is_property_set(n)}
        settings = getattr(scene.motion_toolkit, self.edit.name)
        props.copy_settings(settings, self, self.edit.options, sources.SourceView(self.edit, sources.sources_of(ob)),
                            only=unset)
        for name, value in sources.clip_defaults(self.edit, sources.source_action(self.edit, ob), scene).items():
            if name in unset and not settings.is_property_set(name) and hasattr(self, name):
                setattr(self, name, value)
        for f in selection_fields(self.edit):
            if f.name in unset:
                setattr(self, f.name, ",".join(selected_bones(ob)))

    def execute(self, context: bpy.types.Context) -> set[str]:
        """Check, then run the edit: in steps with a window (from ``invoke``), else at once (scripts,
        redo, background)."""
        ob = context.object
        try:
            options = props.options_from(self.edit.options, self)
        except InputError as exc:
            self.report({"ERROR"}, sources.capitalised(str(exc)))
            return {"CANCELLED"}
        why = sources.problem(self.edit, options, ob, context.scene)
        if why is not None:
            self.report({"ERROR"}, why)
            return {"CANCELLED"}
        self._selected = {f.name: selected_bones(ob) for f in selection_fields(self.edit) if not getattr(self, f.name)}
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        self._steps = self.edit.steps(ob, options, EditContext(scene=context.scene, progress=wm.progress_update))
        if getattr(self, "_interactive", False) and context.window is not None and not self.options.is_repeat:
            context.window.cursor_modal_set("WAIT")
            self._timer = wm.event_timer_add(STEP_SECONDS, window=context.window)
            wm.modal_handler_add(self)
            return {"RUNNING_MODAL"}
        while True:
            done = self.step(context)
            if done is not None:
                return done

    def modal(self, context: bpy.types.Context, event: Any) -> set[str]:
        """One step of the edit per timer event; Esc stops it before it writes anything. Other input
        waits (the edit reads the scene as it was when it started)."""
        if event.type == "ESC" and event.value == "PRESS":
            self._steps.close()         # raises GeneratorExit where the edit waits: nothing written yet
            self.finish(context)
            message = f"{self.bl_label} cancelled: nothing was changed"
            remember_result(context.scene, self.edit, message, None)     # the tab's last-result box
            self.report({"WARNING"}, message)
            return {"CANCELLED"}
        if event.type != "TIMER":       # any window timer's tick: one step (Event has no .timer before 4.4)
            return {"RUNNING_MODAL"}
        done = self.step(context)
        return {"RUNNING_MODAL"} if done is None else done

    def cancel(self, context: bpy.types.Context) -> None:
        """Blender ends the modal run (the window closes, a file is loaded): stop before writing."""
        steps = getattr(self, "_steps", None)
        if steps is not None:
            steps.close()
        self.finish(context)

    def step(self, context: bpy.types.Context) -> set[str] | None:
        """Run the edit's next step; the operator's end state when it ended (done, refused, failed)."""
        try:
            next(self._steps)
            return None
        except StopIteration as stop:
            result = stop.value
        except InputError as exc:
            self.finish(context)
            self.report({"ERROR"}, sources.capitalised(str(exc)))
            return {"CANCELLED"}
        except Exception as exc:  # noqa: BLE001 - an operator must report, not leave a traceback
            self.finish(context)
            self.report({"ERROR"}, f"{self.bl_label} failed: {type(exc).__name__}: {exc}")
            return {"CANCELLED"}
        self.finish(context)
        self.remember(result, self._selected)
        report = self.edit.describe(result)
        remember_result(context.scene, self.edit, report, result.action)
        for w in result.warnings:
            self.report({"WARNING"}, sources.capitalised(w))     # as the UI says it: no command-line flags
        self.report({"INFO"}, report)
        return {"FINISHED"}

    def finish(self, context: bpy.types.Context) -> None:
        """End the progress display, the wait cursor and the timer."""
        wm = context.window_manager
        wm.progress_end()
        if context.screen is not None:      # the sidebar shows the end now, not at the next hover
            for area in context.screen.areas:
                if area.type == "VIEW_3D":
                    area.tag_redraw()
        timer = getattr(self, "_timer", None)
        if timer is not None:
            wm.event_timer_remove(timer)
            self._timer = None
            if context.window is not None:
                context.window.cursor_modal_restore()

    def remember(self, result: EditResult, selected: dict[str, tuple[str, ...]]) -> None:
        """Show in the redo panel what the edit used: the selected bones and the source action."""
        for name, bones in selected.items():
            if bones:
                setattr(self, name, ",".join(bones))
        first = next(iter(sources.action_fields(self.edit.options)), None)
        if first is not None and not getattr(self, first.name) and result.sources:
            setattr(self, first.name, result.sources[0].name)

    def draw(self, context: bpy.types.Context) -> None:
        """The dialog and the Adjust Last Operation panel: the options that apply, in sidebar order."""
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        try:
            current = props.options_from(self.edit.options, self, validate=False)
        except InputError:
            current = None
        main, rare = split_fields(self.edit)
        ob = context.object
        draw_fields(layout, self, main, current, panel=False, hints=field_hints(self.edit, current, ob))
        shown = [f for f in rare if props.in_owner(f, False) and shown_in_ui(current, f)]
        if shown:
            header, body = layout.panel(f"MOTION_{self.edit.name}_options", default_closed=True)
            header.label(text="Options")
            if body is not None:
                draw_fields(body, self, shown, current, panel=False)


def field_hints(edit: Edit, current: Options | None, ob: bpy.types.Object | None) -> dict[str, str]:
    """{field name: text shown under it}: what an empty field will mean (the armature's own action,
    and what the edit's ``hints`` say, such as the splice root it will choose)."""
    hints: dict[str, str] = {}
    if current is None or ob is None or ob.type != "ARMATURE":
        return hints
    first = next(iter(sources.action_fields(edit.options)), None)
    ad = ob.animation_data
    if first is not None and not getattr(current, first.name) and ad and ad.action:
        hints[first.name] = f"Using {ad.action.name}"     # shown by the dialog (the panel draws its own)
    for hint in edit.hints(ob, current):
        if hint.field is not None:
            hints[hint.field] = sources.capitalised(hint.text)
    return hints


def draw_fields(layout: bpy.types.UILayout, owner: Any, field_list: Collection[Field], current: Options | None,
                panel: bool, skip: Collection[str] = (), hints: dict[str, str] | None = None) -> None:
    """Draw ``owner``'s properties for the fields of ``field_list`` that apply to ``current`` (all when None).

    ``owner``: an operator (``panel=False``) or an edit's sidebar settings.
    """
    ob = context_armature()
    for f in field_list:
        if not props.in_owner(f, panel) or f.name in skip or not shown_in_ui(current, f):
            continue
        ui_kind(f).draw(layout, owner, f, panel, ob)
        if hints and f.name in hints:
            row = layout.row()
            row.alignment = "RIGHT"
            row.label(text=hints[f.name], icon="ACTION" if f.kind.holds_action else "BONE_DATA")


def context_armature() -> bpy.types.Object | None:
    """The active object if it is an armature."""
    ob = bpy.context.object
    return ob if ob is not None and ob.type == "ARMATURE" else None


def make_operator(edit: Edit) -> type[bpy.types.Operator]:
    """The operator class of ``edit``: ``bpy.ops.motion.<edit.operator>``."""
    annotations = props.properties(edit.options, panel=False)
    annotations["from_panel"] = BoolProperty(
        name="From Panel", description="Run from the sidebar (its tooltip then says why it is greyed out)",
        default=False, options={"HIDDEN", "SKIP_SAVE"})
    return type(f"MOTION_OT_{edit.operator}", (MotionOperator, bpy.types.Operator), {
        "bl_idname": f"motion.{edit.operator}",
        "bl_label": edit.label,
        "bl_description": edit.description,
        "edit": edit,
        "__annotations__": annotations,
    })


OPERATORS = tuple(make_operator(e) for e in EDITS)


class MOTION_OT_clean_up_results(bpy.types.Operator):
    # In the "anim" category: bpy.ops.motion holds one operator per edit (the extension test lists them).
    bl_idname = "anim.motion_clean_up_results"
    bl_label = "Clean Up Results"
    bl_description = ("Delete the actions Motion Toolkit made that nothing uses any more (kept only in an "
                      "NLA stash) and that have no fake user; asks first, listing them")
    bl_options = {"REGISTER", "UNDO"}
    LISTED_MAX = 20     # names shown in the dialog; the report after names them all

    # What the dialog listed (a JSON list of names): execute removes those and nothing else. Empty when
    # run from a script: whatever is unused then.
    listed: bpy.props.StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # pyright: ignore[reportInvalidTypeForm]

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        names = [a.name for a in write.unused_results()]
        if not names:
            self.report({"INFO"}, "No unused results to remove")
            return {"CANCELLED"}
        self.listed = json.dumps(names)
        title = f"Delete {len(names)} unused result{'s' * (len(names) != 1)}?"
        return context.window_manager.invoke_props_dialog(self, width=360, title=title, confirm_text="Delete")

    def draw(self, context: bpy.types.Context) -> None:
        names = json.loads(self.listed or "[]")
        col = self.layout.column(align=True)
        for name in names[:self.LISTED_MAX]:
            col.label(text=name, icon="ACTION")
        if len(names) > self.LISTED_MAX:
            col.label(text=f"... and {len(names) - self.LISTED_MAX} more")
        self.layout.label(text="Kept: results in use, with a fake user, or copied or renamed by you")

    def execute(self, context: bpy.types.Context) -> set[str]:
        doomed = write.unused_results()
        if self.listed:
            listed = set(json.loads(self.listed))
            doomed = [a for a in doomed if a.name in listed]
        names = write.remove_results(doomed)
        if names:
            self.report({"INFO"}, f"Removed {len(names)} unused result{'s' * (len(names) != 1)}: {', '.join(names)}")
        else:
            self.report({"INFO"}, "No unused results to remove")
        return {"FINISHED"}


class MOTION_OT_append_action(bpy.types.Operator):
    """The file button beside a sidebar's action picker: an action from another file (.blend, .bvh,
    .fbx, .glb/.gltf), brought in with the armature it plays on and set in that picker."""
    bl_idname = "anim.motion_append_action"
    bl_label = "Action from File"
    bl_description = ("Bring in an action from another file (.blend, .bvh, .fbx, .glb, .gltf) with the armature "
                      "it plays on, and pick it")
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"})  # pyright: ignore[reportInvalidTypeForm]
    filter_glob: bpy.props.StringProperty(default="*.blend;*.bvh;*.fbx;*.glb;*.gltf",  # pyright: ignore[reportInvalidTypeForm]
                                          options={"HIDDEN"})
    action_name: bpy.props.StringProperty(  # pyright: ignore[reportInvalidTypeForm]
        name="Action", description="The action's name in the file (empty: the action of its only animated armature)",
        options={"SKIP_SAVE"})
    # Which picker to set: the settings' path in the object named (its per-armature pickers,
    # object.motion_toolkit) or else in the scene (scene.motion_toolkit.<edit>), and the field.
    object: bpy.props.StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # pyright: ignore[reportInvalidTypeForm]
    settings: bpy.props.StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # pyright: ignore[reportInvalidTypeForm]
    field: bpy.props.StringProperty(options={"HIDDEN", "SKIP_SAVE"})  # pyright: ignore[reportInvalidTypeForm]

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            holder = bpy.data.objects.get(self.object) if self.object else context.scene
            if holder is None:
                raise InputError(f"no object named {self.object!r}")
            owner = holder.path_resolve(self.settings) if self.settings else None
            if owner is not None and not hasattr(owner, self.field):
                raise InputError(f"no picker {self.field!r} in {self.settings!r}")
            action, armature = files.append_action(self.filepath, self.action_name)
        except (InputError, ValueError) as exc:
            self.report({"ERROR"}, sources.capitalised(str(exc)))
            return {"CANCELLED"}
        if owner is not None:
            setattr(owner, self.field, action)
        with_armature = f" with its armature {armature.name}" if armature is not None else ""
        self.report({"INFO"}, f"Brought in {action.name}{with_armature} from {bpy.path.basename(self.filepath)}")
        return {"FINISHED"}


class MOTION_MT_edit(bpy.types.Menu):
    bl_idname = "MOTION_MT_edit"
    bl_label = "Motion Toolkit"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.operator_context = "INVOKE_REGION_WIN"
        for op in OPERATORS:
            layout.operator(op.bl_idname, text=op.bl_label.replace(" Motion", "") + "...", icon=op.edit.icon)
        layout.separator()
        layout.operator(MOTION_OT_clean_up_results.bl_idname, icon="TRASH")


def _menu_entry(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.separator()
    self.layout.menu(MOTION_MT_edit.bl_idname)


# Object > Animation, which the Pose menu also shows as its Animation submenu: one place in both modes.
MENUS = ("VIEW3D_MT_object_animation",)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(
    OPERATORS + (MOTION_OT_clean_up_results, MOTION_OT_append_action, MOTION_MT_edit))


def register() -> None:
    _register_classes()
    for menu in MENUS:
        getattr(bpy.types, menu).append(_menu_entry)


def unregister() -> None:
    for menu in MENUS:
        getattr(bpy.types, menu).remove(_menu_entry)
    _unregister_classes()
