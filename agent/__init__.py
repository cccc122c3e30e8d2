"""The agent: command line, executor, episode recording and end-to-end evaluation."""
