"""The Textual front end. Import :func:`tui_irl.app.app.make_app` to build the app."""
