"""datagen: the Blender factory of synthetic human scenes, and the shard format it writes.

Importing ``datagen`` loads neither bpy nor torch; only the Blender module imports bpy.
"""
