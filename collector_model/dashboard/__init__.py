"""The dashboard state and actions, without Streamlit: what the pages call."""
