"""Add-on tests. Blender's user folders go to a temporary directory before anything imports
``bpy`` (``BLENDER_USER_RESOURCES``), so the tests never write into the home folder."""

import os
import tempfile

USER_DIR = tempfile.mkdtemp(prefix="ldp_blender_user_")
os.environ["BLENDER_USER_RESOURCES"] = USER_DIR
