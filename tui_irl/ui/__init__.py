"""The Textual front end. Import :func:`tui_irl.ui.app.make_app` to build the app."""
