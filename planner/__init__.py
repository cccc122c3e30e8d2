"""Task planner: skill-code grammar, task-family dataset generator, LLaMA planner, benchmark."""
