"""The interactive 3-D web viewer (``newtonapf view``), on viser.

One concept per module:

- :mod:`~newtonapf.viewer.server`: the viser server, its host and port checks;
- :mod:`~newtonapf.viewer.geometry`: shapes to viser meshes and poses (lifting planar
  scenes into z = 0), and the camera that frames a scene;
- :mod:`~newtonapf.viewer.draw`: the scene drawn in viser, with its gizmos;
- :mod:`~newtonapf.viewer.live`: the controller loop thread, in real time;
- :mod:`~newtonapf.viewer.panel`: the GUI panel;
- :mod:`~newtonapf.viewer.replay`: a ``plan`` or ``simulate`` CSV played back;
- :mod:`~newtonapf.viewer.screenshot`: a PNG of the page from headless Chromium;
- :mod:`~newtonapf.viewer.app`: the pieces put together, as the command runs them.

Importing this package imports viser (the ``viewer`` extra).
"""
