"""What a user reads and watches: plots, video and the GL backend, the HTML report, thesis tables, progress bars.
May import studies/, scenario/, harness/, plants/, control/ and the top-level helpers; never cli/."""
