"""The bpy adapter: armatures and actions to the core's arrays and back."""
