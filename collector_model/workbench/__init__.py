"""The working session's state and actions, without Streamlit, shared by the pages, the command line and projects.

:mod:`~collector_model.workbench.state` holds the :class:`~collector_model.workbench.state.Workbench`
snapshot (tables, calibration, overrides); :mod:`~collector_model.workbench.staging` the uploads as
given; the ``*_workbench`` modules the actions and tables behind each page. See ``docs/architecture.md``.
"""
