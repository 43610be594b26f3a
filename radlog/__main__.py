"""``python -m radlog`` runs the command line."""

from radlog.cli import main

if __name__ == "__main__":  # not when a spawned worker process imports it as __mp_main__
    main()
