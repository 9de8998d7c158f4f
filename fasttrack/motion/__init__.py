"""fasttrack.motion"""
