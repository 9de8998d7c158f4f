"""fasttrack.vision"""
