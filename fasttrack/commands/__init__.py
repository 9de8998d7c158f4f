"""Sub-commands of the ``fasttrack`` CLI; each module defines HELP, add_arguments(parser), main(args)."""
